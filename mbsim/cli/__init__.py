"""The ``mbsim`` command line: a thin click layer; nothing imports it."""
