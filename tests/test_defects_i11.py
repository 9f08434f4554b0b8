"""Issue #11, item 6: one regression test (or a few) per defect."""
from __future__ import annotations

import os
import re

import numpy as np
import pytest
from click.testing import CliRunner

from _models import tree_model
from mbsim.assembly import compact
from mbsim.assembly.graph import build
from mbsim.assembly.table import terms
from mbsim.cli.main import cli
from mbsim.kernels import hwp as K

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODELS = os.path.join(ROOT, "models")


def invoke(*args):
    """Run mbsim in-process; ``result.output`` holds stdout and stderr."""
    return CliRunner().invoke(cli, [str(a) for a in args])


# -- 1. `mbsim graph` prints the f row the kernels solve --------------------------------
def _evaluate(text: str, g, z) -> float:
    """The printed term ``text`` evaluated at the unknowns ``z`` (positions only)."""
    expr, length = re.fullmatch(r"(.*) − L²\s+\(L = (\S+)\)", text).groups()
    for b, body in enumerate(g.model.bodies):
        for k, c in enumerate("xy"):
            expr = expr.replace(f"{c}⁺[{body.name}]", repr(float(z[2 * b + k])))
    expr = expr.replace("−", "-").replace("²", "**2")
    assert re.fullmatch(r"[-+*() 0-9.e]*", expr), expr  # nothing left unsubstituted
    return eval(expr) - float(length) ** 2


def test_graph_f_row_is_the_kernels_residual():
    model = tree_model(masses=[2.0, 1.0, 3.0], lengths=[1.5, 0.7, 1.1], parents=[-1, 0, 0],
                       angles=[0.4, -0.3, 1.0], pivot=(0.5, -0.25))
    g = build(model)
    rng = np.random.default_rng(11)
    zn = g.z0.copy()
    z = zn + 0.2 * rng.standard_normal(g.nz)  # |d⁺| ≠ L
    R = np.empty(g.nz)
    K.residual(z, zn, 0.0, 0.01, g.elements, R)
    np.testing.assert_allclose(compact.residual(g, z, zn, 0.01), R, rtol=1e-12, atol=1e-12)
    table = terms(g)
    for j, jt in enumerate(model.joints):
        ((_, _, text),) = table[f"f[{jt.name}]"]
        assert "L²" in text and "x⁺" in text and "x[" not in text.replace("x⁺[", "")
        f = R[4 * g.nb + j]
        assert abs(f) > 1e-3  # the state really is off the rod length
        assert _evaluate(text, g, z) == pytest.approx(f, rel=1e-12, abs=1e-12)


def test_graph_cli_says_l_squared():
    result = invoke("graph", os.path.join(MODELS, "double_pendulum.yaml"))
    assert result.exit_code == 0
    row = next(line for line in result.output.splitlines() if line.startswith("f[elbow]"))
    assert row.rstrip().endswith("− L²   (L = 2)"), row


# -- 2. a loop closed onto a grounded chain: one right message, no false one -----------------
LOOP_HEAD = ("mbsim: 1\nname: loop\ngravity: [0, -9.8]\n"
             "bodies: {a: {mass: 1}, b: {mass: 1}, c: {mass: 1}}\njoints:\n")


def _problems(tmp_path, joints: str) -> list[str]:
    f = tmp_path / "loop.yaml"
    f.write_text(LOOP_HEAD + joints)
    result = invoke("validate", f)
    assert result.exit_code == 1 and "Traceback" not in result.output
    return [line for line in result.output.splitlines() if line.startswith(str(f))]


@pytest.mark.parametrize("joints", [
    # j1: ground->a, j2: a->b, j3: b->a, in every file order
    "  j1: {parent: ground, child: a, length: 1}\n  j2: {parent: a, child: b, length: 1}\n"
    "  j3: {parent: b, child: a, length: 1}\n  j4: {parent: b, child: c, length: 1}\n",
    "  j3: {parent: b, child: a, length: 1}\n  j1: {parent: ground, child: a, length: 1}\n"
    "  j2: {parent: a, child: b, length: 1}\n  j4: {parent: b, child: c, length: 1}\n",
    "  j2: {parent: a, child: b, length: 1}\n  j3: {parent: b, child: a, length: 1}\n"
    "  j4: {parent: b, child: c, length: 1}\n  j1: {parent: ground, child: a, length: 1}\n",
], ids=["file-order", "loop-first", "ground-last"])
def test_two_joint_loop_on_a_grounded_chain(tmp_path, joints):
    (row,) = _problems(tmp_path, joints)
    assert "joints.j3.child: body 'a' is already the child of joint 'j1'" in row


@pytest.mark.parametrize("joints", [
    # three-joint loop a->b->c->a, a also hung from ground by j1
    "  j3: {parent: c, child: a, length: 1}\n  j1: {parent: ground, child: a, length: 1}\n"
    "  j2: {parent: a, child: b, length: 1}\n  j4: {parent: b, child: c, length: 1}\n",
    "  j1: {parent: ground, child: a, length: 1}\n  j2: {parent: a, child: b, length: 1}\n"
    "  j4: {parent: b, child: c, length: 1}\n  j3: {parent: c, child: a, length: 1}\n",
], ids=["loop-first", "ground-first"])
def test_three_joint_loop_on_a_grounded_chain(tmp_path, joints):
    (row,) = _problems(tmp_path, joints)
    assert "joints.j3.child: body 'a' is already the child of joint 'j1'" in row
    assert "never reaches ground" not in row


def test_three_joint_loop_off_ground_names_each_joint_once(tmp_path):
    rows = _problems(tmp_path, "  j0: {parent: ground, child: c, length: 1}\n"
                               "  j1: {parent: b, child: a, length: 1}\n"
                               "  j2: {parent: a, child: b, length: 1}\n"
                               "  j3: {parent: b, child: c, length: 1}\n")
    # c hangs from ground by j0, j3 holds it a second time; a and b hang only from each
    # other: j3's row, and one loop row naming j1 and j2 once (it was printed twice)
    assert len(rows) == 2, rows
    assert any("joints.j3.child: body 'c' is already the child of joint 'j0'" in r
               for r in rows)
    (loop,) = [r for r in rows if "never reaches ground" in r]
    assert "joints j1, j2 form a loop" in loop


# -- 3. `mbsim animate --help` names the formats it writes ----------------------------------
def test_animate_help_names_gif_and_mp4():
    result = invoke("animate", "--help")
    assert result.exit_code == 0
    text = " ".join(result.output.split())
    assert "GIF or MP4" in text and "PNG" not in text and "SVG" not in text
    result = invoke("plot", "--help")
    assert "PNG, SVG or PDF" in " ".join(result.output.split())


# -- 4. hinges and no `gravity` key: a warning, gravity stays none ---------------------------
PENDULUM = ("mbsim: 1\nname: p\n{gravity}bodies: {{a: {{mass: 1}}}}\n"
            "joints: {{j: {{parent: ground, child: a, length: 1}}}}\n"
            "initial: {{j: {{angle: 0.5}}}}\nsimulation: {{t_end: 0.05, dt: 0.01}}\n")


@pytest.mark.parametrize("command", ["validate", "run"])
def test_no_gravity_key_warns(tmp_path, command):
    f = tmp_path / "p.yaml"
    f.write_text(PENDULUM.format(gravity=""))
    extra = ["-o", tmp_path / "p.h5"] if command == "run" else []
    result = invoke(command, f, *extra)
    assert result.exit_code == 0, result.output
    (row,) = [line for line in result.output.splitlines() if "warning:" in line]
    assert row.startswith(f"{f}:1:1: warning: ") and "no 'gravity' key" in row
    assert "gravity: [0, -9.807]" in row and "defaults to none" in row
    from mbsim.model.loader import load_model
    assert tuple(load_model(f).gravity) == (0.0, 0.0)  # the default is unchanged


def test_explicit_zero_gravity_and_shipped_models_do_not_warn(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text(PENDULUM.format(gravity="gravity: [0, 0]\n"))
    paths = [f] + sorted(os.path.join(MODELS, m) for m in os.listdir(MODELS)
                         if m.endswith(".yaml"))
    for path in paths:
        result = invoke("validate", path)
        assert result.exit_code == 0 and "warning" not in result.output, result.output


# -- 5. "max Newton iterations" is per solve, never above simulation.max_iterations ----------
def test_max_iterations_counts_one_solve_not_a_substepped_step(tmp_path):
    from _models import seed_double_pendulum
    from mbsim.cli.run import _summary_lines
    from mbsim.solver.driver import simulate

    model = seed_double_pendulum(angles=np.radians([90.0, 90.0]), t_end=20.0, dt=0.5)
    model = model.with_simulation(max_iterations=8)
    s = simulate(model)
    c = s.counters
    assert s.status.state == "finished" and c["substepped_steps"] > 0
    assert 0 < c["max_iterations"] <= 8
    # the totals stay honest: a sub-stepped step costs its failed attempt plus its sub-steps
    assert c["iterations"] > 8 * c["substepped_steps"]
    text = "\n".join(_summary_lines(s, model, "x.h5", {}))
    assert f"max {c['max_iterations']} in one solve" in text
    assert "per step (including retries and sub-steps)" in text


# -- 6. a run failing at its first step: no "nan of real time" ------------------------------
def test_run_failing_at_first_step_says_no_step_completed(tmp_path):
    model = tmp_path / "stiff.yaml"
    text = open(os.path.join(MODELS, "double_pendulum.yaml")).read()
    model.write_text(text.replace("tolerance: 1.0e-10", "tolerance: 1.0e-10\n  max_iterations: 1"))
    result = invoke("run", model, "-o", tmp_path / "failed.h5", "--t-end", "1")
    assert result.exit_code == 1 and "did not converge" in result.output
    assert "nan" not in result.output
    assert "(no step completed)" in result.output


# -- 7. the reference marcher's prepare() loads/compiles its kernels -------------------------
PREPARE = """
import sys; sys.path.insert(0, 'tests')
from _models import seed_double_pendulum
from mbsim.kernels.tree_ode import tree_rhs, tree_samples
from mbsim.solver.reference import ReferenceMarcher
m = ReferenceMarcher(seed_double_pendulum(t_end=0.1, dt=0.01))
before = (len(tree_rhs.signatures), len(tree_samples.signatures))
m.prepare()
after = (len(tree_rhs.signatures), len(tree_samples.signatures))
print(before, after)
"""


def test_reference_prepare_loads_the_kernels():
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", PREPARE], cwd=ROOT, check=True,
                         capture_output=True, text=True).stdout.split("\n")[0]
    assert out == "(0, 0) (1, 1)", out  # nothing loaded when made, both after prepare()


def test_reference_summary_times_prepare_apart():
    from _models import seed_double_pendulum
    from mbsim.kernels.tree_ode import tree_rhs, tree_samples
    from mbsim.solver.driver import simulate

    s = simulate(seed_double_pendulum(t_end=0.1, dt=0.01), method="reference")
    assert s.status.state == "finished" and s.prepare_time > 0 and s.wall_time > 0
    assert tree_rhs.signatures and tree_samples.signatures


# -- 8. make_marcher refuses options its method does not take --------------------------------
def test_make_marcher_refuses_unknown_options():
    from _models import seed_double_pendulum
    from mbsim.solver.driver import make_marcher, simulate

    model = seed_double_pendulum(t_end=0.1, dt=0.01)
    # the scheme registry's SchemeOptionError (a ValueError) names the option and the rest
    from mbsim.schemes.base import SchemeOptionError

    with pytest.raises(SchemeOptionError, match=r"method 'hwp' has no option 'rtol': it "
                                                r"takes order, composition"):
        make_marcher(model, "hwp", rtol=1e-8)
    with pytest.raises(SchemeOptionError, match=r"'rtl': it takes rtol, atol, integrator"):
        make_marcher(model, "reference", rtl=1e-8)
    with pytest.raises(SchemeOptionError, match="'tolerance'"):
        simulate(model, method="hwp", tolerance=1e-6)
    with pytest.raises(ValueError, match="unknown method"):
        make_marcher(model, "rk4")
    assert make_marcher(model, "reference", rtol=1e-8, integrator="RK45").rtol == 1e-8


# -- 9. `mbsim new chain`: any sensible length, an angle per joint; `info` summarises --------
def test_new_chain_takes_an_angle_per_joint(tmp_path):
    from mbsim.model.loader import load_model

    f = tmp_path / "bent.yaml"
    result = invoke("new", "--links", 4, "--angle", "90 deg,45 deg", "--angle", "-0.5",
                    "-o", f)
    assert result.exit_code == 0, result.output
    m = load_model(f)
    np.testing.assert_allclose(m.initial.angle, [np.pi / 2, np.pi / 4, -0.5, 0.0])
    assert load_model(tmp_path / "bent.yaml").sections[0].record  # still a valid section
    result = invoke("new", "--links", 2, "--angle", "1,2,3")
    assert result.exit_code == 2 and "3 angles for 2 joints" in result.output
    result = invoke("new", "--links", 2, "--angle", "1,fast")
    assert result.exit_code == 2 and "--angle" in result.output
    help_text = " ".join(invoke("new", "--help").output.split())
    assert "repeat the option or give a comma list" in help_text


def test_new_chain_of_the_most_links_validates_and_info_summarises(tmp_path):
    from mbsim.cli.new import MAX_LINKS
    from mbsim.model.loader import load_model

    assert MAX_LINKS >= 1000
    f = tmp_path / "long.yaml"
    angles = ",".join(["0.1"] * MAX_LINKS)  # the longest file: an angle for every joint
    result = invoke("new", "--links", MAX_LINKS, "--angle", angles, "-o", f)
    assert result.exit_code == 0, result.output
    m = load_model(f)
    assert len(m.bodies) == MAX_LINKS and np.allclose(m.initial.angle, 0.1)
    assert invoke("new", "--links", MAX_LINKS + 1).exit_code == 2
    f.write_text(f.read_text().replace("t_end: 10 ", "t_end: 0.02"))
    h5 = tmp_path / "long.h5"
    assert invoke("run", f, "-o", h5, "-q").exit_code == 0
    text = invoke("info", h5).output
    rest = f"… and {MAX_LINKS - 5:,} more ({MAX_LINKS:,} in all)"
    assert f"bodies   b1, b2, b3, b4, b5, {rest}" in text
    assert f"joints   j1, j2, j3, j4, j5, {rest}" in text
    assert "b6" not in text and "j999" not in text
    assert len(text) < 1000
    full = invoke("info", h5, "--json").output
    assert '"b1000"' in full  # --json keeps every name
