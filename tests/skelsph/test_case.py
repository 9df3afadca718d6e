"""Case files: every case loads at every tier; every kind of bad input gets one clear line naming the
file, the key and the value; the CLI exits 2 without a traceback."""

import json
import subprocess
import sys
import textwrap

import pytest

from skelsph.case import available_cases, load_case, read_case_tables, read_toml
from skelsph.schema import CaseError

CASES = [p.stem for p in available_cases()]


@pytest.mark.parametrize("name", CASES)
def test_every_case_loads_at_every_tier(name):
    tiers = read_case_tables(next(p for p in available_cases() if p.stem == name)).get("tiers", {})
    assert "coarse" in tiers and "fine" in tiers
    for tier in tiers:
        case = load_case(name, tier=tier)
        assert case.name == name
        assert len(case.hash) == 16


def test_tiers_change_the_resolution_and_the_hash():
    coarse, fine = load_case("dam_break_2d", "coarse"), load_case("dam_break_2d", "fine")
    assert fine["sph"]["spacing"] == pytest.approx(coarse["sph"]["spacing"] / 2)
    assert coarse.hash != fine.hash


def test_overrides_reach_effects_and_tolerances():
    case = load_case("dam_break_2d", overrides={"effects.artificial_viscosity_monaghan1992.alpha": 0.5,
                                                "validation.tolerances.front_shift.max": 0.3})
    assert case.effect("artificial_viscosity_monaghan1992")["alpha"] == 0.5
    assert case["validation"]["tolerances"]["front_shift"]["max"] == 0.3


BASE = (read_toml(next(p for p in available_cases() if p.stem == "free_fall")))


def write_case(tmp_path, text):
    path = tmp_path / "bad.toml"
    path.write_text(textwrap.dedent(text))
    return path


GOOD = """
[case]
name = "bad"
description = "x"
dimension = 2
[time]
end = 0.1
step = "fixed"
dt = 0.01
output_interval = 0.05
[fluid]
rest_density = 1000.0
[sph]
spacing = 0.1
[domain]
lower = [0.0, 0.0]
upper = [1.0, 1.0]
[[fluid_blocks]]
lower = [0.0, 0.0]
upper = [0.5, 0.5]
[[effects]]
type = "gravity"
acceleration = [0.0, -9.81]
"""


@pytest.mark.parametrize(
    "old, new, key, value_text",
    [
        ("spacing = 0.1", "spacing = 0.1\nspacingg = 2", "sph.spacingg", "2"),             # unknown key
        ("rest_density = 1000.0", "", "fluid.rest_density", "<missing>"),                   # missing key
        ("spacing = 0.1", 'spacing = "fine"', "sph.spacing", "'fine'"),                     # wrong type
        ("spacing = 0.1", "spacing = 0.0", "sph.spacing", "0.0"),                           # spacing <= 0
        ("spacing = 0.1", "spacing = -0.1", "sph.spacing", "-0.1"),
        ("rest_density = 1000.0", "rest_density = -1.0", "fluid.rest_density", "-1.0"),    # negative density
        ('type = "gravity"', 'type = "antigravity"', "effects[0].type", "'antigravity'"),  # unknown effect
        ("end = 0.1", "end = 0.1\nstart = 0.5", "time.end", "0.1"),                         # end before start
        ("dimension = 2", "dimension = 4", "case.dimension", "4"),
        ("acceleration = [0.0, -9.81]", "acceleration = [0.0, -9.81, 0.0]", "effects.gravity.acceleration", "[0.0, -9.81, 0.0]"),
        ("spacing = 0.1", "spacing = nan", "sph.spacing", "nan"),
        ("spacing = 0.1", "spacing = inf", "sph.spacing", "inf"),
        ("upper = [0.5, 0.5]", "upper = [-0.5, 0.5]", "fluid_blocks[0].upper", "[-0.5, 0.5]"),
    ],
)
def test_bad_values_are_refused_naming_file_key_and_value(tmp_path, old, new, key, value_text):
    assert old in GOOD
    path = write_case(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(CaseError) as info:
        load_case(path, tier=None)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith("bad.toml: ")
    assert f"'{key}'" in msg
    assert value_text in msg


def test_good_case_loads(tmp_path):
    case = load_case(write_case(tmp_path, GOOD), tier=None)
    assert case["time"]["integrator"] == "symplectic_euler"  # default from the schema


def test_malformed_toml_is_refused(tmp_path):
    path = write_case(tmp_path, GOOD + "\n[broken\n")
    with pytest.raises(CaseError, match="bad.toml: key 'toml'.*malformed TOML"):
        load_case(path, tier=None)


def test_missing_file_and_unknown_case_are_refused(tmp_path):
    with pytest.raises(CaseError, match="does not exist"):
        load_case(tmp_path / "nope.toml")
    with pytest.raises(CaseError, match="no such case"):
        load_case("no_such_case")
    with pytest.raises(CaseError, match="did you mean dam_break_2d"):  # the nearest names are suggested
        load_case("dam_brake_2d")


@pytest.mark.parametrize("key", ["sph.no_such_key", "nosection.x", "effects.viscosity_mueller2003.kinematic_viscosity", ""])
def test_overrides_that_name_no_key_are_refused(key):
    with pytest.raises(CaseError, match="names no"):
        load_case("free_fall", overrides={key: 1.0})


def test_unknown_tier_is_refused():
    with pytest.raises(CaseError, match="no such tier"):
        load_case("free_fall", tier="ultra")


def test_a_case_without_tiers_runs_with_its_own_values_at_any_tier(tmp_path):
    path = write_case(tmp_path, GOOD)
    assert "tiers" not in GOOD
    assert load_case(path, tier="coarse")["sph"]["spacing"] == load_case(path, tier=None)["sph"]["spacing"]


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "skelsph.cli", *args], capture_output=True, text=True, timeout=120)


def test_cli_exits_2_with_one_line_and_no_traceback(tmp_path):
    path = write_case(tmp_path, GOOD.replace("spacing = 0.1", "spacing = -0.1"))
    for args in (["run", str(path), "--tier", "coarse"], ["run", "free_fall", "--set", "sph.spacing=-1"],
                 ["run", "free_fall", "--set", "sph.nokey=1"], ["validate", "no_such_case"]):
        out = _cli(*args, "--out", str(tmp_path / "o"))
        assert out.returncode == 2, (args, out.stderr)
        assert "Traceback" not in out.stderr
        lines = out.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ")


def test_cli_lists_cases_with_what_each_needs():
    """`skelsph cases` lists every case with the extras a run of it needs beyond the core; `show` says it too."""
    out = _cli("cases")
    assert out.returncode == 0
    for name in ("free_fall", "hydrostatic_column_2d", "hydrostatic_column_3d", "dam_break_2d", "dam_break_3d"):
        assert name in out.stdout
    needs = {line.split()[0]: line.split()[3] for line in out.stdout.splitlines() if len(line.split()) > 3}
    assert needs["couette_2d"] == "eulerian" and needs["letters_path_2d"] == "crosscheck,viz"
    assert needs["free_fall"] == "-" and needs["sphere_keyframe_2d"] == "crosscheck"
    assert "needs: eulerian" in _cli("show", "couette_2d").stderr


def test_report_from_missing_or_empty_results_exits_2_and_writes_nothing(tmp_path):
    (tmp_path / "empty").mkdir()
    for runs in (tmp_path / "missing", tmp_path / "empty"):
        out = _cli("report", "--from-results", str(runs), "--out", str(tmp_path / "page"))
        assert out.returncode == 2 and "--from-results" in out.stderr and out.stderr.count("\n") == 1
        assert not (tmp_path / "page").exists()


def test_show_prints_the_resolved_case_its_gates_and_its_size(tmp_path):
    """stdout is the resolved case, a file that loads (the add-a-case tutorial's first step, with its name
    set to the file's stem as the tutorial says); the gates and the size go to stderr."""
    out = _cli("show", "hydrostatic_column_2d", "--tier", "fine")
    assert out.returncode == 0, out.stderr
    assert '"sph.spacing" = 0.01' in out.stdout and "spacing = 0.01" in out.stdout
    assert "pressure_l1                  max 0.003" in out.stderr and "about 2500 fluid" in out.stderr
    assert "gates" not in out.stdout
    mine = tmp_path / "my_column.toml"
    mine.write_text(out.stdout.replace('name = "hydrostatic_column_2d"', 'name = "my_column"'))
    case = load_case(mine, tier=None)
    assert case["sph"]["spacing"] == 0.01 and case.name == "my_column"
    assert _cli("show", "no_such_case").returncode == 2


def test_validate_takes_a_variant(tmp_path):
    out = _cli("validate", "free_fall", "--variant", "numba", "--out", str(tmp_path), "--no-frames", "--jobs", "1")
    assert out.returncode == 0, out.stderr
    summary = json.loads((tmp_path / "validation.json").read_text())
    assert summary["variant"] == "numba" and summary["cases"]["free_fall"]["variant"] == "numba"


@pytest.mark.slow(seconds=25)  # the hand's skeleton and fit
def test_fluid_from_the_fitted_counts_places_their_sum(tmp_path):
    """count = "fit": the fluid is sum_i n_i lattice cells (n_i = W_i (sqrt(pi) h_i)^d / m), where the
    fitted density is highest; the threshold form places another number. With the mass-conserving fit
    (letters_path_2d) the sum is the target's lattice count V / dx^d (within 3 %, the issue's bound; exact
    to the solver's tolerance), the paper's free fit places 3-15 % more."""
    import re

    import numpy as np

    from skelsph.build import build
    from skelsph.data import CASES_DIR

    # the letters' scene with its fluid from the fit at the paths' start instead of the source block, the
    # letters starting apart (0.2 m between their paths' first offsets) and no contours (a cheaper fit)
    text = (CASES_DIR / "letters_path_2d.toml").read_text()
    text = re.sub(r"\[\[fluid_blocks\]\][^\n]*\nlower = [^\n]*\nupper = [^\n]*\n", '[fluid_from_control]\ncount = "fit"\n', text)
    text = re.sub(r"^contour_spacing = .*$", "contour_spacing = 0.0", text, flags=re.M)
    for now, apart in (("[0.067, -0.299]", "[0.0, -0.3]"), ("[0.009, -0.309]", "[-0.2, -0.3]"),
                       ("[-0.063, -0.301]", "[0.2, -0.3]")):
        assert now in text
        text = text.replace(f"offsets = [{now}", f"offsets = [{apart}")
    path = tmp_path / "letters_path_2d.toml"
    path.write_text(text)
    case = load_case(path)
    assert case["fluid_from_control"]["count"] == "fit" and not case["fluid_blocks"]
    fit = build(case)
    control = next(e for e in fit.effects if e.name == "skeletal_control")
    m = case["fluid"]["rest_density"] * case["sph"]["spacing"] ** 2
    assert int(fit.state.fluid.sum()) == int(round(control.initial_fit().particle_counts(m).sum()))
    cells = int(control.skeletons[-1].grid.mask.sum())
    assert abs(fit.state.fluid.sum() / cells - 1.0) <= 0.03
    free = build(load_case(path, overrides={"effects.skeletal_control.fit_mass": "free"}))
    assert 1.03 < free.state.fluid.sum() / cells < 1.15  # the free fit's Gaussian tails carry extra mass
    threshold = build(load_case(path, overrides={"fluid_from_control.count": "threshold"}))
    assert threshold.state.fluid.sum() != fit.state.fluid.sum()
    rho = control.initial_density(fit.state.position[fit.state.fluid])
    assert np.all(rho >= 0.3 * case["fluid"]["rest_density"])  # the cells of highest density, not a scatter


def _keyframed_from_blocks(path):
    """A control case whose fluid starts as blocks and is driven through keyframed targets."""
    raw = read_toml(path)
    control = [e for e in raw.get("effects", []) if e.get("type") == "skeletal_control"]
    return bool(raw.get("fluid_blocks")) and any(e.get("keyframes") for e in control)


CONTROL_FROM_BLOCKS = [p.stem for p in available_cases() if _keyframed_from_blocks(p)]


@pytest.mark.parametrize("name", CONTROL_FROM_BLOCKS)
def test_the_fluid_holds_the_target_volume_at_every_tier(name):
    """A keyframed shape can form only if the fluid has its volume: at every tier, the fluid blocks'
    lattice (n dx^d, what build_state places) holds the last keyframe target's volume within 3 % (the
    issue's bound for the fitted counts). A block whose side is not a whole number of spacings loses
    the rest: the liquid hand's 0.112 m cube at dx = 0.005 m held 22^3 cells, 5.3 % short, and its thumb
    went unfilled."""
    import math

    from reference.control.targets import make_target
    from skelsph.build import block_points
    import numpy as np

    for tier in ("coarse", "fine"):
        case = load_case(name, tier=tier)
        dx, dim = case["sph"]["spacing"], case.dim
        n = sum(len(block_points(b, dx, np.random.default_rng(0))) for b in case["fluid_blocks"])
        control = next(e for e in case["effects"] if e["type"] == "skeletal_control")
        last = sorted(control["keyframes"], key=lambda k: k["time"])[-1]
        target = make_target(last["target"], dim)
        volume = target.exact_volume() if hasattr(target, "exact_volume") else target.volume(dx / 4)
        assert math.isclose(n * dx**dim, volume, rel_tol=0.03), (name, tier, n * dx**dim / volume)


TWINS = {"dam_break_2d_dfsph": "dam_break_2d", "dam_break_3d_dfsph": "dam_break_3d",
         "dam_break_obstacle_3d_dfsph": "dam_break_obstacle_3d", "taylor_green_plain_2d": "taylor_green_2d",
         "hand_liquid_3d_dfsph": "hand_liquid_3d", "hand_liquid_3d_paper": "hand_liquid_3d",
         "hand_smoke_3d_paper": "hand_smoke_3d", "hydrostatic_column_2d_dfsph": "hydrostatic_column_2d",
         "hydrostatic_column_3d_dfsph": "hydrostatic_column_3d", "letters_path_2d_paper": "letters_path_2d",
         "sphere_keyframe_2d_paper": "sphere_keyframe_2d", "sphere_keyframe_3d_paper": "sphere_keyframe_3d"}


def test_the_twins_state_only_their_differences():
    """Every solver or method twin extends its base case and writes only what differs (at most half of
    its base's lines); `skelsph show` prints it resolved, without extends."""
    from skelsph.case import case_path, read_toml

    from skelsph.case import read_case_tables

    def restated(mine, theirs, where=""):
        """Keys of ``mine`` whose values equal ``theirs``' (the base's): what a twin need not write."""
        same = []
        for key, value in mine.items():
            if isinstance(value, dict) and isinstance(theirs.get(key), dict):
                same += restated(value, theirs[key], f"{where}{key}.")
            elif key in theirs and theirs[key] == value:
                same.append(where + key)
        return same

    for twin, base in TWINS.items():
        raw = read_toml(case_path(twin))
        assert raw["case"]["extends"] == base, twin
        tables = read_case_tables(case_path(base))
        same = restated({k: v for k, v in raw.items() if k not in ("case", "effects")}, tables)
        for entry in raw.get("effects", []):
            theirs = next((e for e in tables["effects"] if e["type"] == entry["type"]), {})
            same += [f"effects.{entry['type']}.{k}" for k in restated(entry, theirs) if k != "type"]
        assert not same, (twin, same)
        assert len(case_path(twin).read_text().splitlines()) < len(case_path(base).read_text().splitlines()), twin
    out = _cli("show", "sphere_keyframe_2d_paper")
    assert out.returncode == 0 and "extends" not in out.stdout and 'type = "pressure_mueller2003"' in out.stdout


def _write(folder, name, text):
    (folder / f"{name}.toml").write_text(text)
    return folder / f"{name}.toml"


BASE = '''[case]
name = "base"
description = "a tank"
dimension = 2
[time]
end = 0.1
output_interval = 0.05
observe_interval = 0.01
[fluid]
rest_density = 1000.0
eos = { type = "ideal_gas", stiffness = 100.0 }
[sph]
spacing = 0.01
[domain]
lower = [0.0, 0.0]
upper = [1.0, 1.0]
[[fluid_blocks]]
lower = [0.1, 0.1]
upper = [0.3, 0.3]
[[effects]]
type = "gravity"
acceleration = [0.0, -9.81]
ramp_time = 0.1
[[effects]]
type = "pressure_monaghan1992"
[[effects]]
type = "viscosity_morris1997"
kinematic_viscosity = 1.0e-3
[validation]
type = "stability"
reference_speed = 1.0
[validation.tolerances]
wall_crossings = { max = 0 }
kinetic_energy_max = { max = 1.0 }
[tiers.coarse]
"sph.spacing" = 0.02
"validation.tolerances.kinetic_energy_max.max" = 2.0
'''


def test_a_case_extends_another_by_its_differences(tmp_path):
    """Tables merge key by key; effects by type (changed in place, replaced in place, removed, inserted);
    drop removes keys of the base, tier overrides included; the result is a case like any other."""
    _write(tmp_path, "base", BASE)
    child = _write(tmp_path, "child", '''[case]
extends = "base.toml"
drop = ["effects.gravity.ramp_time", 'tiers.coarse."validation.tolerances.kinetic_energy_max.max"']
name = "child"
[time]
end = 0.2
[[effects]]
type = "gravity"
acceleration = [0.0, -1.0]
[[effects]]
type = "pressure_mueller2003"
replaces = "pressure_monaghan1992"
[[effects]]
type = "velocity_damping"
rate = 1.0
release_time = 0.05
before = "viscosity_morris1997"
[validation.tolerances]
kinetic_energy_max = { max = 0.5 }
''')
    case = load_case(child, tier="coarse")
    base = load_case(tmp_path / "base.toml", tier="coarse")
    assert case.name == "child" and case["case"]["description"] == "a tank" and case["time"]["end"] == 0.2
    assert [e["type"] for e in case["effects"]] == ["gravity", "pressure_mueller2003", "velocity_damping",
                                                    "viscosity_morris1997"]
    assert case.effect("gravity")["acceleration"] == [0.0, -1.0] and case.effect("gravity")["ramp_time"] == 0.0
    assert case["validation"]["tolerances"]["kinetic_energy_max"]["max"] == 0.5  # the tier no longer sets 2.0
    assert base["validation"]["tolerances"]["kinetic_energy_max"]["max"] == 2.0
    assert case["sph"]["spacing"] == 0.02 and case["fluid_blocks"] == base["fluid_blocks"]
    removed = _write(tmp_path, "less", '[case]\nextends = "base.toml"\nname = "less"\ndrop = ["validation"]\n'
                     '[[effects]]\ntype = "viscosity_morris1997"\nremove = true\n')
    less = load_case(removed, tier=None)
    assert less["validation"] is None and [e["type"] for e in less["effects"]] == ["gravity", "pressure_monaghan1992"]


@pytest.mark.parametrize("text, file, key", [
    ('[case]\nextends = "nowhere"\nname = "child"\n', "child.toml", "case.extends"),
    ('[case]\nextends = "child.toml"\nname = "child"\n', "child.toml", "case.extends"),  # itself
    ('[case]\nextends = "base.toml"\nname = "child"\ndrop = ["convergence"]\n', "child.toml", "case.drop"),
    ('[case]\nextends = "base.toml"\nname = "child"\n[[effects]]\ntype = "gravity"\nreplaces = "skeletal_control"\n',
     "child.toml", "effects[0]"),
    ('[case]\nextends = "base.toml"\nname = "child"\n[time]\nend = -1.0\n', "child.toml", "time.end"),
    ('[case]\nextends = "broken.toml"\nname = "child"\n', "broken.toml", "sph.spacing"),  # the base is wrong
])
def test_an_error_names_the_file_in_the_chain_that_is_wrong(tmp_path, text, file, key):
    _write(tmp_path, "base", BASE)
    _write(tmp_path, "broken", BASE.replace('name = "base"', 'name = "broken"').replace("spacing = 0.01", "spacing = -0.01"))
    with pytest.raises(CaseError) as err:
        load_case(_write(tmp_path, "child", text), tier=None)
    assert err.value.file == file and err.value.key == key, str(err.value)
