"""The mechanism model: resolved types (:mod:`.types`) and the file loader (:mod:`.loader`).

Only the types are imported here, so later stages (assembly, solver) can use them without
pulling in YAML or jsonschema; load files with :func:`mbsim.load_model` or
:func:`mbsim.model.loader.load_model`.
"""
from mbsim.model.types import (GROUND, Body, InitialState, Joint, Model, Output, Section,
                               Simulation)

__all__ = ["GROUND", "Body", "InitialState", "Joint", "Model", "Output", "Section",
           "Simulation"]
