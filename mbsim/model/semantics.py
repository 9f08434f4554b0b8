"""Semantic checks and resolution: from schema-valid SI data to a :class:`Model`.

The schema checks the shape of a file; this module checks what it means: names resolve,
the joints form one tree hanging from ground, initial conditions fit the rods, the time
settings make sense. All problems are collected and reported at once.
"""
from __future__ import annotations

import heapq
import math
from typing import Any

from mbsim.errors import MbsimError, Problem
from mbsim.model import schema as sch
from mbsim.elements.registry import TYPES
from mbsim.model.types import (GROUND, Body, Element, InitialState, Joint, Model, Output,
                               Section, Simulation)
from mbsim.model.validation import suggest
from mbsim.model.yamlsource import Source
from mbsim.solver.base import MAX_STEPS, TIME_RESOLUTION, time_axis_problems

JOINT_FORM = ("angle", "rate")
TIME = "time"  # the name of a section's crossing-time dataset (mbsim.results.layout)
BODY_FORM = ("position", "velocity")


def resolve_model(source: Source, data: dict[str, Any]) -> Model:
    """Check defaulted SI ``data`` (from ``source``) and build the :class:`Model`.

    Raises
    ------
    MbsimError
        With every problem found.
    """
    if data["mbsim"] == 2:  # rigid bodies and hinges at points: mbsim.model.semantics2
        from mbsim.model.semantics2 import resolve_model_2

        return resolve_model_2(source, data)
    checker = _Checker(source, data)
    order = checker.check()
    if checker.problems:
        raise MbsimError(checker.problems)
    initial = checker.initial_state(order)
    if checker.problems:
        raise MbsimError(checker.problems)
    return _build(source, data, order, initial)


class _Checker:
    def __init__(self, source: Source, data: dict[str, Any]):
        self.source = source
        self.data = data
        self.raw = source.data  # as written, before defaults
        self.problems: list[Problem] = []
        self.bodies: dict[str, dict] = data["bodies"]
        self.joints: dict[str, dict] = data.get("joints", {})
        self.forces: dict[str, dict] = data.get("forces", {})
        # bodies that forces act on but no joint holds: free, their initial state in body form
        self.free: set[str] = set()

    def add(self, path: tuple, message: str, hint: str = "", *, key: bool = False) -> None:
        self.problems.append(self.source.problem(path, message, hint, key=key))

    # -- structure --------------------------------------------------------------------
    def check(self) -> list[str]:
        """Run every check; return the joint names, parents first (stable in file order)."""
        self._check_names()
        for name, joint in self.joints.items():
            self._check_joint(name, joint)
        self._check_forces()
        if self.source.data.get("mbsim") == 1:
            self._check_drives()
        order = self._tree()
        self._check_initial()
        self._check_sections()
        self._check_time()
        return order

    def _check_names(self) -> None:
        for name in self.joints:
            if name in self.bodies:
                self.add(("joints", name), f"'{name}' is already the name of a body",
                         "names must be unique across bodies and joints", key=True)

    def _check_drives(self) -> None:
        """Format 1 has no drives (they are format 2's: :mod:`mbsim.model.semantics2`)."""
        if self.raw.get("drives"):
            self.add(("drives",), "drives (prescribed motion) need format 2", "write "
                     "'mbsim: 2' and the mechanism in format 2 (rigid bodies or point masses "
                     "joined by hinges at points; see docs/format.md)", key=True)

    def _check_forces(self) -> None:
        """Each force entry by its element type's own checks (:mod:`mbsim.elements`)."""
        by_type = {t.type_name: t for t in TYPES if t.collection == "forces"}
        held = {j["child"] for j in self.joints.values()}
        for name, entry in self.forces.items():
            if name in self.bodies or name in self.joints:
                self.add(("forces", name), f"'{name}' is already the name of a "
                         f"{'body' if name in self.bodies else 'joint'}",
                         "names must be unique across bodies, joints and forces", key=True)
            t = by_type[entry["type"]]
            t.check(self, name, entry)
            for body in t.bodies(entry):
                if body in self.bodies and body not in held:
                    self.free.add(body)

    def _check_joint(self, name: str, joint: dict) -> None:
        parent = joint["parent"]
        path = ("joints", name)
        self._check_ends(path, parent, joint["child"])
        if parent != GROUND and "at" in self.raw["joints"][name]:
            self.add(path + ("at",), "'at' is only for a joint whose parent is ground",
                     f"remove it: the pivot of this joint is its parent body '{parent}'",
                     key=True)

    def _check_ends(self, path: tuple, parent: str, child: str) -> None:
        """The parent (ground or a body) and child (a body, not the parent) of a joint."""
        if parent != GROUND and parent not in self.bodies:
            self.add(path + ("parent",), f"unknown parent '{parent}'",
                     suggest(parent, [GROUND, *self.bodies])
                     or f"use 'ground' or a body: {', '.join(self.bodies)}")
        if child == GROUND:
            self.add(path + ("child",), "ground cannot be a child",
                     "ground is fixed; make it the parent")
        elif child not in self.bodies:
            self.add(path + ("child",), f"unknown child '{child}'",
                     suggest(child, self.bodies) or f"use a body: {', '.join(self.bodies)}")
        elif child == parent:
            self.add(path + ("child",), f"the joint joins '{child}' to itself",
                     "a joint's child must differ from its parent")

    def _tree(self) -> list[str]:
        holders: dict[str, list[str]] = {b: [] for b in self.bodies}
        order = self._parents_first()
        for name, joint in self.joints.items():
            if joint["child"] in holders:
                holders[joint["child"]].append(name)
        for names in holders.values():
            # the joint that hangs the body from ground holds it; the others close a loop
            names.sort(key=lambda n: n not in order)
        for body, names in holders.items():
            if not names and body not in self.free:
                self.add(("bodies", body), f"body '{body}' is not connected to ground: no "
                         "joint has it as its child", "add a joint with 'child: "
                         f"{body}'", key=True)
            for extra in names[1:]:
                self.add(("joints", extra, "child"), f"body '{body}' is already the child "
                         f"of joint '{names[0]}': closed loops are not supported yet in "
                         "format 1", "each body is the child of exactly one joint")
        order = self._parents_first()
        in_order = set(order)
        holder = {body: names[0] for body, names in holders.items() if names}
        reported: set[str] = set()
        for name, joint in self.joints.items():
            if name in in_order or name in reported or joint["parent"] not in self.bodies:
                continue
            loop = self._loop_from(name, holder)
            if loop and loop[0] not in reported:  # a loop walked into from outside it: once
                reported.update(loop)
                self.add(("joints", loop[0]), "joints " + ", ".join(loop) + " form a loop "
                         "that never reaches ground", "one of the chain's joints needs "
                         "'parent: ground'", key=True)
            # else: the chain stops at a body no joint holds, reported above
        return order

    def _parents_first(self) -> list[str]:
        """Joints reachable from ground, each after its parent's joint, else in file order.

        At each point the earliest joint in file order whose parent is placed (and whose
        child is a body not yet placed) goes next: a heap of ready joints by file index,
        so a long chain takes n log n, not n^2.
        """
        index = {name: i for i, name in enumerate(self.joints)}
        by_parent: dict[str, list[str]] = {}
        for name, joint in self.joints.items():
            by_parent.setdefault(joint["parent"], []).append(name)
        order: list[str] = []
        placed = {GROUND} | self.free
        ready = [index[name] for root in sorted(placed) for name in by_parent.get(root, [])]
        heapq.heapify(ready)
        names = list(self.joints)
        while ready:
            name = names[heapq.heappop(ready)]
            child = self.joints[name]["child"]
            if child in placed or child not in self.bodies:
                continue
            order.append(name)
            placed.add(child)
            for nxt in by_parent.get(child, []):
                heapq.heappush(ready, index[nxt])
        return order

    def _loop_from(self, name: str, by_child: dict[str, str]) -> list[str]:
        """The joints of a loop reached by walking parents up from joint ``name`` through
        each body's holding joint (``by_child``), or [] where the walk reaches ground."""
        seen: list[str] = []
        current = name
        while current is not None and current not in seen:
            seen.append(current)
            current = by_child.get(self.joints[current]["parent"])
        if current is None:
            return []
        return sorted(seen[seen.index(current):], key=list(self.joints).index)

    # -- initial, sections, time ---------------------------------------------------------
    def _check_initial(self) -> None:
        raw = self.raw.get("initial", {}) or {}
        child_of = {j["child"]: n for n, j in self.joints.items()}
        for key, path, given in self._initial_entries():
            if key in self.joints:
                self._not_body_form(key, given)
                child = self.joints[key]["child"]
                if child in raw and "position" in raw[child] and given & set(JOINT_FORM):
                    self.add(path, f"both the angle of joint '{key}' and the position of "
                             f"its child '{child}' are given", "give one or the other",
                             key=True)
            elif key in self.bodies:
                wrong = sorted(given & set(JOINT_FORM))
                if wrong:
                    holder = child_of.get(key, "?")
                    self.add(path + (wrong[0],), f"'{key}' is a body: give its position and "
                             f"velocity, not {' and '.join(wrong)}", "angle and rate are for "
                             f"joints: use 'initial.{holder}'", key=True)
                elif "position" not in given:
                    self.add(path, f"missing 'position' for body '{key}'",
                             "body form needs 'position: [x, y]'", key=True)
            else:
                self.add(path, f"'{key}' is neither a joint nor a body",
                         suggest(key, [*self.joints, *self.bodies])
                         or "name a joint (angle, rate) or a body (position, velocity)",
                         key=True)

    def _initial_entries(self):
        """``(key, path, keys given)`` of each entry of the file's ``initial``."""
        for key, entry in (self.raw.get("initial", {}) or {}).items():
            yield key, ("initial", key), set(entry) if isinstance(entry, dict) else set()

    def _not_body_form(self, joint: str, given: set) -> None:
        """A joint's initial entry gives position or velocity (a body's)."""
        wrong = sorted(given & set(BODY_FORM))
        if wrong:
            self.add(("initial", joint, wrong[0]), f"'{joint}' is a joint: give its angle "
                     f"and rate, not {' and '.join(wrong)}", "position and velocity are "
                     f"for bodies: the child of '{joint}' is "
                     f"'{self.joints[joint]['child']}'", key=True)

    def _check_sections(self) -> None:
        for name, section in self.data.get("sections", {}).items():
            path = ("sections", name)
            if "every" in section:
                self._check_time_section(name, section)
            elif "phase" in section:
                self.add(path + ("phase",), f"section '{name}' has a 'phase' but no 'every': "
                         "a phase is for time sections", f"add 'every: T' (the period) to "
                         f"make '{name}' a time section, or remove 'phase'", key=True)
            if "every" not in section and section["joint"] not in self.joints:
                self.add(path + ("joint",), f"unknown joint '{section['joint']}'",
                         suggest(section["joint"], self.joints)
                         or f"use a joint: {', '.join(self.joints)}")
            for i, joint in enumerate(section.get("record", [])):
                if joint not in self.joints:
                    self.add(path + ("record", i), f"unknown joint '{joint}'",
                             suggest(joint, self.joints)
                             or f"use a joint: {', '.join(self.joints)}")
            # the results file keeps /sections/<name>/time next to /sections/<name>/<joint>
            recorded = section["record"] if "record" in section else list(self.joints)
            if TIME in recorded:
                where = (path + ("record", recorded.index(TIME)) if "record" in section
                         else ("joints", TIME))
                self.add(where, f"section '{name}' records a joint named '{TIME}', which "
                         f"the results file cannot hold: /sections/{name}/{TIME} is the "
                         "section's crossing times", f"rename the joint '{TIME}', or "
                         + ("leave it out of 'record'" if "record" in section else
                            f"give section '{name}' a 'record' list without it"),
                         key="record" not in section)

    def _check_time_section(self, name: str, section: dict) -> None:
        """A time section (``every``): no angle section's keys, and times the run resolves."""
        path = ("sections", name)
        raw = (self.raw.get("sections") or {}).get(name) or {}
        for key in ("joint", "angle", "direction"):
            if key in raw:
                what = ("'joint' and 'every' together" if key == "joint" else
                        f"'{key}' with 'every'")
                self.add(path + (key,), f"section '{name}' has {what}: 'every' makes it a time "
                         f"section (a point every {section['every']:g} s), which has no "
                         f"{key}", "remove 'every' (and 'phase') for an angle section, or "
                         f"remove '{key}'" + (", 'angle' and 'direction'" if key == "joint"
                                              else "") + " for a time section", key=True)
        sim = self.data["simulation"]
        every, phase = section["every"], section["phase"]
        scale = max(abs(sim["t_start"]), abs(sim["t_end"]), abs(phase))
        if not (math.isfinite(every) and math.isfinite(phase) and every > 0):
            return  # reported by the schema
        if math.ulp(scale) > TIME_RESOLUTION * every:
            self.add(path + ("every",), f"every = {every:g} s is too short for times near "
                     f"{scale:g} s (float64 numbers {math.ulp(scale):.3g} s apart, more than "
                     f"{TIME_RESOLUTION:g} x every): the section times cannot be resolved",
                     "give a longer period, or a phase and times nearer 0")
        elif (sim["t_end"] - sim["t_start"]) / every > MAX_STEPS:
            self.add(path + ("every",), f"every = {every:g} s gives more than {MAX_STEPS:.0e} "
                     "section points over the run", "give a longer period")

    def _check_time(self) -> None:
        sim = self.data["simulation"]
        for problem in time_axis_problems(sim["t_start"], sim["t_end"], sim["dt"]):
            self.add(("simulation", problem.key), problem.message, problem.hint)

    # -- initial state ------------------------------------------------------------------
    def initial_state(self, order: list[str]) -> InitialState:
        """Joint angles and rates (``order``), body positions and velocities (file order).

        Body-form entries are checked against the rods (schema's ``x-relative-tolerance``),
        turned into angle and rate, and every position and velocity is then rebuilt from
        angles and rates, so the state is consistent to round-off.
        """
        entries = self.data.get("initial", {})
        tol = sch.resolve({"$ref": "#/$defs/initial_entry"})["x-relative-tolerance"]
        entry_schema = {"$ref": "#/$defs/initial_entry"}
        blank = sch.to_si(sch.apply_defaults({}, entry_schema), self.add, entry_schema)
        pos: dict[str, tuple[float, float]] = {}
        vel: dict[str, tuple[float, float]] = {}
        # a rod given in body form is checked between the positions the file gives for its
        # two ends (not where a rejected parent would have been put)
        written: dict[str, tuple[tuple[float, float], tuple[float, float]]] = {}
        angle: list[float] = []
        rate: list[float] = []
        for body in self.bodies:
            if body in self.free:
                entry = entries.get(body, {})
                if "position" not in entry:
                    self.add(("bodies", body), f"body '{body}' is free (held by forces, by "
                             f"no joint): give its initial position", f"add 'initial.{body}: "
                             "{position: [x, y]}' (velocity defaults to [0, 0])", key=True)
                    pos[body], vel[body] = (0.0, 0.0), (0.0, 0.0)
                    continue
                pos[body] = tuple(entry["position"])
                vel[body] = tuple(entry["velocity"])
        for name in order:
            joint = self.joints[name]
            child, length = joint["child"], joint["length"]
            if joint["parent"] == GROUND:
                pivot, pivot_v = tuple(joint["at"]), (0.0, 0.0)
            else:
                pivot, pivot_v = written.get(joint["parent"],
                                             (pos[joint["parent"]], vel[joint["parent"]]))
            if "position" in entries.get(child, {}):
                written[child] = (tuple(entries[child]["position"]),
                                  tuple(entries[child]["velocity"]))
                theta, omega = self._from_body(name, entries[child], pivot, pivot_v, tol)
            else:
                entry = entries.get(name, blank)
                theta, omega = entry["angle"], entry["rate"]
            s, c = math.sin(theta), math.cos(theta)
            pos[child] = (pivot[0] + length * s, pivot[1] - length * c)
            vel[child] = (pivot_v[0] + length * omega * c, pivot_v[1] + length * omega * s)
            angle.append(theta)
            rate.append(omega)
        return InitialState(angle=tuple(angle), rate=tuple(rate),
                            position=tuple(pos[b] for b in self.bodies),
                            velocity=tuple(vel[b] for b in self.bodies))

    def _from_body(self, joint: str, entry: dict, pivot: tuple, pivot_v: tuple,
                   tol: float) -> tuple[float, float]:
        length = self.joints[joint]["length"]
        child = self.joints[joint]["child"]
        dx, dy = entry["position"][0] - pivot[0], entry["position"][1] - pivot[1]
        wx, wy = entry["velocity"][0] - pivot_v[0], entry["velocity"][1] - pivot_v[1]
        distance = math.hypot(dx, dy)
        off = abs(distance - length)
        if off > tol * length:
            self.add(("initial", child, "position"),
                     f"the position is {off:.3g} m off the rod of joint '{joint}': it is "
                     f"{distance:.6g} m from the pivot ({pivot[0]:.6g}, {pivot[1]:.6g}), the "
                     f"length is {length:.6g} m (allowed: {tol:g} * length = "
                     f"{tol * length:.3g} m)", f"move '{child}' onto the circle (with enough "
                     f"digits: rounded coordinates are rarely within {tol:g}), or give "
                     f"'initial.{joint}.angle' instead")
            return 0.0, 0.0
        along = (dx * wx + dy * wy) / distance
        speed = math.hypot(wx, wy)
        allowed = tol * (speed + length * 1.0)  # 1.0: length times one per second, in m/s
        if abs(along) > allowed:
            self.add(("initial", child, "velocity"),
                     f"the velocity relative to the pivot has {along:.3g} m/s along the rod "
                     f"of joint '{joint}' (allowed: {allowed:.3g} m/s); a rigid rod keeps "
                     "the distance fixed", "give a velocity perpendicular to the rod, or "
                     f"'initial.{joint}.rate' instead")
        return math.atan2(dx, -dy), (dx * wy - dy * wx) / length**2


def section(name: str, s: dict, record: tuple) -> Section:
    """The :class:`Section` of a checked, defaulted SI ``sections`` entry (both formats)."""
    if "every" in s:
        return Section(name=name, joint="", angle=0.0, direction="both", record=record,
                       every=float(s["every"]), phase=float(s["phase"]))
    return Section(name=name, joint=s["joint"], angle=s["angle"], direction=s["direction"],
                   record=record)


def _build(source: Source, data: dict, order: list[str], initial: InitialState) -> Model:
    bodies = tuple(Body(name=n, mass=b["mass"], type=b["type"])
                   for n, b in data["bodies"].items())
    joints = []
    for name in order:
        j = data["joints"][name]
        at = tuple(j["at"]) if j["parent"] == GROUND else None
        joints.append(Joint(name=name, parent=j["parent"], child=j["child"],
                            length=j["length"], at=at, type=j["type"]))
    everyone = tuple(order)
    sections = tuple(
        section(n, s,
                # x-default "all joints": no record list means every joint, in model order
                tuple(s["record"]) if "record" in s else everyone)
        for n, s in data["sections"].items())
    sim = data["simulation"]
    return Model(
        name=data["name"], gravity=tuple(data["gravity"]), bodies=bodies,
        joints=tuple(joints), initial=initial,
        simulation=Simulation(t_end=sim["t_end"], dt=sim["dt"], tolerance=sim["tolerance"],
                              max_iterations=int(sim["max_iterations"]),
                              t_start=sim["t_start"]),
        output=Output(every=int(data["output"]["every"])), sections=sections,
        description=data["description"], space=data["space"],
        forces=tuple(Element(n, {t.type_name: t.name for t in TYPES}[f["type"]], dict(f))
                     for n, f in data.get("forces", {}).items()),
        format_version=int(data["mbsim"]), source_path=source.file, source_text=source.text)
