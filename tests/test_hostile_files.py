"""Issue 26: the hostile-input suite on the file kinds beside the model.

Like ``test_hostile_toml_documents`` (tests/test_field_trial.py), every case starts from a
valid file and mutates fields with hostile values: sources and requirement files
(``hexlin.budget``), rigid and modal structure files (``hexlin.bode --base``), design
study files and the study folder a run leaves behind (``hexlin.design``, with and without
``--resume``). Each case must exit 0 with finite JSON outputs or exit 2 with one stderr
line under 400 characters, leave no staging file, keep every file it did not write (a
sentinel in the output folder, the inputs, a secret beside them) and never print the
content of ``secret.txt``, however the input names it.
"""

import contextlib
import hashlib
import io
import json
import math
import pathlib
import re
import shutil

import pytest
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st

pytest.importorskip("pyarrow")

from hexlin.budget import example_path  # noqa: E402
from hexlin.cli.bode import main as bode_main  # noqa: E402
from hexlin.cli.budget import main as budget_main  # noqa: E402
from hexlin.cli.design import main as design_main  # noqa: E402
from hexlin.structure.examples import write_panel  # noqa: E402

pytestmark = pytest.mark.slow

SECRET = "SECRET-CANARY-123"
PROGRESS = re.compile(r"hexlin\.(?:design: \d+/\d+ designs|budget: \d+/\d+ line points)")
SENTINEL = "sentinel: hexlin did not write this\n"

SOURCES = """[[sources]]
kind = "wheel"
name = "RW1"
position = [0.10, 0.0, 0.05]
axis = [0.0, 0.0, 1.0]
speed_rpm = [0.0, 6000.0]
speed_points = 4
coefficient_speed_unit = "rad/s"
radial_force = [[1.01, 2.18e-7], [14.5, 8.10e-9]]
radial_torque = [[1.01, 6.30e-9], [14.49, 3.70e-10]]
[[sources]]
kind = "tonal"
name = "cooler"
fundamental_hz = 50.0
position = [0.0, -0.08, 0.02]
[[sources.harmonics]]
order = 1
force = [0.0, 0.0, 0.05]
force_phase_deg = [0.0, 0.0, 90.0]
[[sources]]
kind = "asd"
name = "bb"
file = "broadband_asd.csv"
"""
SOURCE_FIELDS = ["kind", "name", "position", "axis", "speed_rpm", "speed_points",
                 "coefficient_speed_unit", "radial_force", "radial_torque", "fundamental_hz",
                 "order", "force", "force_phase_deg", "file"]
REQUIREMENT_FIELDS = ["name", "kind", "points"]

RIGID = """[structure]
kind = "rigid"
mass = 30.0
inertia = [1.0, 1.3, 2.0]
cm = [0.0, 0.0, -0.35]
[structure.mount]
stiffness = [1e6, 1e6, 2e6, 1e5, 1e5, 1e5]
damping = [100, 100, 100, 10, 10, 10]
"""
STRUCTURE_FIELDS = ["kind", "name", "mass", "inertia", "cm", "stiffness", "damping", "file",
                    "modal_damping", "outputs"]

STUDY = """model = "hexapod2"
constraints = ["f1_hz >= 1.0"]
[parameters]
"hexapod.gamma" = [0.9, 1.9]
"strut.eta_t" = { values = [0.5, 0.7] }
[search]
method = "grid"
budget = 4
seed = 2
points = 2
[[objectives]]
metric = "isotropy"
[[objectives]]
metric = "moment_plateau_db"
[metrics]
band_hz = [1.0, 100.0, 10]
[output]
best = 1
"""
STUDY_FIELDS = ["model", "constraints", '"hexapod.gamma"', '"strut.eta_t"', "method",
                "budget", "seed", "points", "metric", "band_hz", "best"]

# TOML values: numbers at the edges, nan/inf (bare and as strings), wrong types, huge and
# deep lists, long strings, control characters, paths outside the inputs and to the secret.
POOL = [0, -1, 1e308, -1e308, 1e-320, "1" + "0" * 400, "nan", "inf", "-inf", '"nan"',
        '"inf"', "true", "[]", "[1, 2]", "[[1, 2], [3]]", "{a = 1}", "{}", '"rigid"',
        '"__import__(\'os\')"', '"a\\nb"', '"\\u0007\\u001b[31mred\\r"', '"' + "x" * 5000 + '"',
        '"/etc/passwd"', '"../x"', '"secret.txt"', '"../secret.txt"', '"."', '""',
        "[" * 50 + "]" * 50, "[" + ", ".join(["1e308"] * 5000) + "]",
        "[" + ", ".join(["[1.0, 1e-3]"] * 3000) + "]"]
# A field name of its own: an unknown key in the last table, an empty or unknown table.
EXTRA = ["+unknown", "+table", "+array"]


def _mutate(text: str, field: str, value) -> str:
    if field == "+unknown":
        return text + f"no_such_key = {value}\n"
    if field == "+table":
        return text + "[no_such_table]\n"
    if field == "+array":
        return text + "[[sources]]\n"
    lines = []
    for line in text.splitlines():
        key = line.split(" = ")[0]
        lines.append(f"{key} = {value}" if key == field else line)
    return "\n".join(lines) + "\n"


def _mutations(fields):
    return st.lists(st.tuples(st.sampled_from(fields + EXTRA), st.sampled_from(POOL)),
                    min_size=1, max_size=3)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """The valid files every case starts from (written once)."""
    root = tmp_path_factory.mktemp("hostile-inputs")
    (root / "sources.toml").write_text(SOURCES)
    shutil.copy(example_path("broadband_asd.csv"), root / "broadband_asd.csv")
    shutil.copy(example_path("wheel_requirement.toml"), root / "requirement.toml")
    (root / "rigid.toml").write_text(RIGID)
    write_panel(root, n_modes=4)
    (root / "study.toml").write_text(STUDY)
    return root


@pytest.fixture(autouse=True)
def _no_png_rendering(monkeypatch):
    """Figures are built from the data but not rendered (rendering is most of a run's
    time and has its own tests); the stub still writes the staged file."""
    from matplotlib.figure import Figure

    def savefig(self, fname, *args, **kwargs):
        if hasattr(fname, "write"):
            fname.write(b"\x89PNG stub")
        else:
            pathlib.Path(fname).write_bytes(b"\x89PNG stub")
    monkeypatch.setattr(Figure, "savefig", savefig)


def _case(tmp_path_factory, inputs):
    """A fresh case folder: the inputs, ``secret.txt`` beside them and ``../secret.txt``
    one level up, and an output folder holding a sentinel."""
    tmp = tmp_path_factory.mktemp("hostile")
    (tmp / "secret.txt").write_text(SECRET)
    case = tmp / "in"
    shutil.copytree(inputs, case)
    (case / "secret.txt").write_text(SECRET)
    out = case / "out"
    out.mkdir()
    (out / "sentinel.txt").write_text(SENTINEL)
    return tmp, case, out


def _snapshot(root: pathlib.Path, skip=()) -> dict:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()
            and not any(part in skip for part in p.relative_to(root).parts)}


def _finite(value) -> bool:
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, dict):
        return all(_finite(v) for v in value.values())
    if isinstance(value, list):
        return all(_finite(v) for v in value)
    return True


def _reject_constant(name):
    raise AssertionError(f"JSON holds {name}")


def _run(main, argv):
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def _check(prog, code, stdout, stderr, tmp, out, before, skip=("out",), given=True):
    if given:
        event(f"exit {code}")  # --hypothesis-show-statistics: how many cases ran through
    assert SECRET not in stdout and SECRET not in stderr, (stdout[:300], stderr[:300])
    lines = [line for line in stderr.splitlines() if line.strip()
             and ": warning: " not in line and not PROGRESS.match(line)]
    if code == 0:
        assert not lines, stderr
        for path in out.rglob("*.json"):
            doc = json.loads(path.read_text(), parse_constant=_reject_constant)
            assert _finite(doc), path
    else:
        assert code == 2, stderr
        assert len(lines) == 1 and lines[0].startswith(f"{prog}: error: "), stderr
        assert len(lines[0]) < 400, lines[0][:300]
    staged = [p for p in out.rglob("*") if p.name.endswith((".partial", ".tmp"))]
    assert not staged, staged
    assert (out / "sentinel.txt").read_text() == SENTINEL
    assert (tmp / "secret.txt").read_text() == SECRET
    assert _snapshot(tmp / "in", skip) == before


#: A mutation that leaves the file as it is: the valid run, which must exit 0.
UNCHANGED = [("no_such_field", 0)]

SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                      HealthCheck.too_slow])


# ------------------------------------------------------------------ sources, requirements

@settings(max_examples=40, **SETTINGS)
@given(_mutations(SOURCE_FIELDS))
@example(UNCHANGED)  # unchanged: the valid file runs (exit 0)
def test_hostile_sources_files(tmp_path_factory, inputs, mutations):
    tmp, case, out = _case(tmp_path_factory, inputs)
    text = SOURCES
    for field, value in mutations:
        text = _mutate(text, field, value)
    (case / "sources.toml").write_text(text)
    before = _snapshot(case, ("out",))
    code, stdout, stderr = _run(budget_main, [
        "hexapod2", "--points", "16", "--bc", "pin-slider",
        "--sources", str(case / "sources.toml"), "--out", str(out)])
    assert code == 0 or mutations != UNCHANGED, stderr
    _check("hexlin.budget", code, stdout, stderr, tmp, out, before)


@settings(max_examples=30, **SETTINGS)
@given(_mutations(REQUIREMENT_FIELDS))
@example(UNCHANGED)  # unchanged: the valid file runs (exit 0)
def test_hostile_requirement_files(tmp_path_factory, inputs, mutations):
    tmp, case, out = _case(tmp_path_factory, inputs)
    text = (inputs / "requirement.toml").read_text()
    for field, value in mutations:
        text = _mutate(text, field, value)
    (case / "requirement.toml").write_text(text)
    before = _snapshot(case, ("out",))
    code, stdout, stderr = _run(budget_main, [
        "hexapod2", "--points", "16", "--bc", "pin-slider",
        "--sources", str(case / "sources.toml"),
        "--requirement", str(case / "requirement.toml"), "--out", str(out)])
    assert code == 0 or mutations != UNCHANGED, stderr
    _check("hexlin.budget", code, stdout, stderr, tmp, out, before)


# ------------------------------------------------------------------ structures

@settings(max_examples=40, **SETTINGS)
@given(st.sampled_from(["rigid.toml", "panel_modes.toml"]), _mutations(STRUCTURE_FIELDS))
@example("panel_modes.toml", UNCHANGED)  # unchanged: exit 0
def test_hostile_structure_files(tmp_path_factory, inputs, name, mutations):
    tmp, case, out = _case(tmp_path_factory, inputs)
    text = (inputs / name).read_text()
    for field, value in mutations:
        text = _mutate(text, field, value)
    (case / name).write_text(text)
    before = _snapshot(case, ("out",))
    code, stdout, stderr = _run(bode_main, [
        "hexapod2", "--points", "4", "--base", str(case / name), "--out", str(out)])
    assert code == 0 or mutations != UNCHANGED, stderr
    _check("hexlin.bode", code, stdout, stderr, tmp, out, before)


# ------------------------------------------------------------------ study files

@settings(max_examples=30, **SETTINGS)
@given(_mutations(STUDY_FIELDS))
@example(UNCHANGED)  # unchanged: the valid file runs (exit 0)
def test_hostile_study_files(tmp_path_factory, inputs, mutations):
    tmp, case, out = _case(tmp_path_factory, inputs)
    text = STUDY
    for field, value in mutations:
        text = _mutate(text, field, value)
    (case / "study.toml").write_text(text)
    before = _snapshot(case, ("out",))
    code, stdout, stderr = _run(design_main, [str(case / "study.toml"), "--out", str(out)])
    assert code == 0 or mutations != UNCHANGED, stderr
    _check("hexlin.design", code, stdout, stderr, tmp, out, before)


# ------------------------------------------------------------------ study folders

@pytest.fixture(scope="module")
def finished_study(tmp_path_factory, inputs):
    """The output folder of the valid study, run once."""
    out = tmp_path_factory.mktemp("finished") / "out"
    from _pytest.monkeypatch import MonkeyPatch
    with MonkeyPatch.context() as mp:
        from matplotlib.figure import Figure
        mp.setattr(Figure, "savefig", lambda self, f, *a, **k: (
            f.write(b"\x89PNG stub") if hasattr(f, "write")
            else pathlib.Path(f).write_bytes(b"\x89PNG stub")))
        code, _, stderr = _run(design_main, [str(inputs / "study.toml"), "--out", str(out)])
    assert code == 0, stderr
    return out


JSON_POOL = [None, 0, -1, 1e308, True, "", "x" * 5000, "../secret.txt", "/etc/passwd",
             "sentinel.txt", "..", ".", "chunks", "study.toml", "\u0007\x1b[31m", [], {},
             ["../secret.txt"], ["sentinel.txt"], ["/etc/passwd"], [".."], ["chunks"],
             ["../study.toml"], [1, None], [[0, 1]], [[-1, 10 ** 6]], [[0, 1]] * 5000,
             ["f%d" % i for i in range(3000)], {"a": 1}]
MANIFEST_FIELDS = ["format", "files"]
STATE_FIELDS = ["format", "study", "fingerprint", "chunks", "complete"]
TEXTS = ["", "{", "null", "[]", SECRET, "\x00" * 100, "{" * 5000, '{"format": 1e999}']


@st.composite
def _folder_mutation(draw):
    target = draw(st.sampled_from([".hexlin-design.json", "chunks/study.json",
                                   "chunks/chunk-000000.parquet"]))
    if target.endswith(".parquet") or draw(st.booleans()) and draw(st.booleans()):
        return target, None, draw(st.sampled_from(TEXTS + ["PAR1" + "x" * 100]))
    fields = MANIFEST_FIELDS if target == ".hexlin-design.json" else STATE_FIELDS
    return target, draw(st.sampled_from(fields + ["unknown"])), draw(st.sampled_from(JSON_POOL))


@settings(max_examples=40, **SETTINGS)
@given(st.lists(_folder_mutation(), min_size=1, max_size=2), st.booleans())
def test_hostile_study_folders(tmp_path_factory, inputs, finished_study, mutations, resume):
    tmp, case, out = _case(tmp_path_factory, inputs)
    shutil.rmtree(out)
    shutil.copytree(finished_study, out)
    (out / "sentinel.txt").write_text(SENTINEL)
    for target, field, value in mutations:
        path = out / target
        if field is None:
            path.write_text(value)
            continue
        try:
            doc = json.loads(path.read_text())
        except ValueError:
            doc = {}
        if not isinstance(doc, dict):
            doc = {}
        doc[field] = value
        path.write_text(json.dumps(doc))
    before = _snapshot(case, ("out",))
    code, stdout, stderr = _run(design_main, [
        str(case / "study.toml"), "--out", str(out), *(["--resume"] if resume else [])])
    _check("hexlin.design", code, stdout, stderr, tmp, out, before)


# ------------------------------------------------------------------ the secret, named as data

@pytest.mark.parametrize("reference", ['"secret.txt"', '"../secret.txt"', '"/etc/passwd"',
                                       '"out/sentinel.txt"', '"."'])
@pytest.mark.parametrize("kind", ["sources", "structure", "study"])
def test_files_named_hostilely_are_not_shown(tmp_path_factory, inputs, kind, reference):
    tmp, case, out = _case(tmp_path_factory, inputs)
    if kind == "sources":
        (case / "sources.toml").write_text(_mutate(SOURCES, "file", reference))
        main, prog, argv = budget_main, "hexlin.budget", [
            "hexapod2", "--points", "16", "--sources", str(case / "sources.toml")]
    elif kind == "structure":
        text = _mutate((inputs / "panel_modes.toml").read_text(), "file", reference)
        (case / "panel_modes.toml").write_text(text)
        main, prog, argv = bode_main, "hexlin.bode", [
            "hexapod2", "--points", "4", "--base", str(case / "panel_modes.toml")]
    else:
        (case / "study.toml").write_text(_mutate(STUDY, "model", reference))
        main, prog, argv = design_main, "hexlin.design", [str(case / "study.toml")]
    before = _snapshot(case, ("out",))
    code, stdout, stderr = _run(main, argv + ["--out", str(out)])
    assert code == 2, stderr
    _check(prog, code, stdout, stderr, tmp, out, before, given=False)
