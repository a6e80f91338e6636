"""Tests of the user profile (TOML) and the bundled paper profile."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import pytest

from shared_control.data import (
    FORCE_STATES,
    PAPER_PROFILE_PATH,
    Loop,
    Profile,
    SubtaskSpec,
    default_profile,
)
from shared_control.errors import ProfileError, SharedControlError, UnknownLabelError

ROOT = Path(__file__).resolve().parents[2]

PAPER_ACTUATIONS = {
    "open_hand", "relax", "power_grasp", "closed_pinch", "open_pinch", "key_grip",
    "finger_point", "l_grip", "wrist_flex", "wrist_extend", "wrist_pronate", "wrist_supinate",
    "two_finger_closed_pinch", "tripod_grip", "hook_grip", "spherical_grip", "tighten_grip",
    "hold", "release",
}  # fmt: skip


@pytest.fixture(scope="module")
def paper() -> Profile:
    return default_profile()


def small_dict() -> dict:
    """A small valid profile as plain data."""
    return {
        "name": "tiny",
        "actuations": ["open_hand", "power_grasp", "tighten_grip", "hold", "release"],
        "safe_actuation": "hold",
        "adl": [
            {
                "name": "open_jar",
                "subtask": [
                    {"name": "reach", "force_independent": True, "actuation": "open_hand"},
                    {
                        "name": "untwist",
                        "force_independent": False,
                        "actuation": {
                            "no_contact": "open_hand",
                            "touch": "power_grasp",
                            "slipping": "tighten_grip",
                            "gripping": "hold",
                        },
                        "hints": {"motion": "twist", "contact": True, "grip": 0.5},
                    },
                    {"name": "realign", "force_independent": True, "actuation": "release"},
                    {"name": "place_cap", "force_independent": True, "actuation": "release"},
                ],
                "loop": [
                    {"first": "untwist", "last": "realign", "min_repeats": 2, "max_repeats": 4}
                ],
            }
        ],
    }


# -- the paper profile ------------------------------------------------------------------------


def test_paper_counts(paper):
    assert paper.name == "paper"
    assert paper.adls == (
        "open_jar", "comb_hair", "screw_lightbulb", "tie_shoelaces", "drink_from_cup",
        "brush_teeth",
    )  # fmt: skip
    assert paper.n_subtasks == 75
    assert sum(len(paper.subtasks(a)) for a in paper.adls) == 75
    assert paper.n_force_independent == 22
    assert len(paper.actuations) == 19
    assert set(paper.actuations) == PAPER_ACTUATIONS
    assert paper.safe_actuation == "hold"
    items = list(paper.items())
    assert len(items) == 300  # naive program vector
    dependent = [i for i in items if not paper.is_force_independent(i[0], i[1])]
    assert len(dependent) == 212  # PV1 of the two-PV model
    pruned = len(dependent) + paper.n_force_independent
    assert pruned == 234


def test_paper_every_actuation_used(paper):
    used = {act for *_, act in paper.items()}
    assert used == set(paper.actuations)


def test_paper_force_independent_are_constant(paper):
    for adl in paper.adls:
        for s in paper.subtasks(adl):
            acts = {paper.actuation(adl, s, f) for f in FORCE_STATES}
            assert (len(acts) == 1) == paper.is_force_independent(adl, s), (adl, s)


def test_paper_loops(paper):
    recurrent = [a for a in paper.adls if paper.loops(a)]
    assert {"open_jar", "comb_hair", "screw_lightbulb", "tie_shoelaces"} <= set(recurrent)
    (jar,) = paper.loops("open_jar")
    assert jar == Loop("untwist", "realign", 2, 6)
    order = paper.habitual_order("open_jar", {0: 3})
    assert order.count("untwist") == 3
    # The paper: realign is followed by untwist, except after the last turn, by place_cap.
    nexts = {order[i + 1] for i, s in enumerate(order[:-1]) if s == "realign"}
    assert nexts == {"untwist", "place_cap"}


def test_paper_file_canonical_and_the_only_copy(paper):
    with open(PAPER_PROFILE_PATH, "rb") as fh:
        assert tomllib.load(fh) == paper.to_dict()
    assert PAPER_PROFILE_PATH.parent.name == "profiles" and PAPER_PROFILE_PATH.parent.parent.name \
        == "data"  # the package copy, what default_profile() loads and the wheel ships
    assert not (ROOT / "profiles" / "paper.toml").exists()  # no second copy to keep equal


def test_paper_hints(paper):
    spec = paper.subtask_spec("open_jar", "untwist")
    assert isinstance(spec, SubtaskSpec)
    assert spec.name == "untwist" and not spec.force_independent
    assert spec.actuations["gripping"] == "wrist_supinate"
    assert spec.hints["motion"] == "twist"
    assert spec.hints["contact"] is True
    with pytest.raises(TypeError):
        spec.actuations["touch"] = "hold"  # read-only


# -- accessors --------------------------------------------------------------------------------


def test_accessors_small():
    p = Profile.from_dict(small_dict())
    assert p.subtasks("open_jar") == ("reach", "untwist", "realign", "place_cap")
    assert p.is_force_independent("open_jar", "reach")
    assert not p.is_force_independent("open_jar", "untwist")
    assert p.actuation("open_jar", "untwist", "touch") == "power_grasp"
    assert p.actuation("open_jar", "reach", "gripping") == "open_hand"
    assert p.n_subtasks == 4 and p.n_force_independent == 3
    assert len(list(p.items())) == 16


def test_unknown_labels_name_the_label_and_known_ones(paper):
    with pytest.raises(UnknownLabelError, match=r"bake_cake.*open_jar"):
        paper.subtasks("bake_cake")
    with pytest.raises(UnknownLabelError, match=r"fly.*reach_jar"):
        paper.actuation("open_jar", "fly", "touch")
    with pytest.raises(UnknownLabelError, match=r"squeezing.*no_contact"):
        paper.actuation("open_jar", "untwist", "squeezing")
    with pytest.raises(UnknownLabelError):
        paper.loops("nope")


def test_habitual_order_and_segments():
    p = Profile.from_dict(small_dict())
    assert p.habitual_order("open_jar") == [
        "reach", "untwist", "realign", "untwist", "realign", "place_cap",
    ]  # fmt: skip
    (lp,) = p.loops("open_jar")
    segs = p.habitual_segments("open_jar", {lp: 3})
    assert [s for s, _ in segs].count("untwist") == 3
    assert [f for _, f in segs] == [False, False, False, False, False, True, True, False]
    with pytest.raises(ValueError, match=r"\[2, 4\]"):
        p.habitual_order("open_jar", {0: 5})
    with pytest.raises(ValueError):
        p.habitual_order("open_jar", {0: 1})
    with pytest.raises(UnknownLabelError):
        p.habitual_order("open_jar", {3: 2})


def test_self_loop_and_unbounded_loop_with_exit():
    d = small_dict()
    d["adl"][0]["loop"] = [{"first": "untwist", "last": "untwist", "min_repeats": 1}]
    p = Profile.from_dict(d)
    assert p.loops("open_jar") == (Loop("untwist", "untwist", 1, None),)
    assert p.habitual_order("open_jar", {0: 4}).count("untwist") == 4


# -- round trips ------------------------------------------------------------------------------


def test_round_trip_dict_and_toml(paper, tmp_path):
    d = paper.to_dict()
    again = Profile.from_dict(copy.deepcopy(d))
    assert again == paper and again.to_dict() == d
    text = PAPER_PROFILE_PATH.read_text("utf-8")
    assert Profile.loads(text) == paper
    f = tmp_path / "p.toml"
    f.write_bytes(PAPER_PROFILE_PATH.read_bytes())
    assert Profile.load(f) == paper
    assert Profile.load(str(f)).source == str(f)


def test_force_independent_inferred_from_string():
    d = small_dict()
    del d["adl"][0]["subtask"][0]["force_independent"]
    del d["adl"][0]["subtask"][1]["force_independent"]
    p = Profile.from_dict(d)
    assert p.is_force_independent("open_jar", "reach")
    assert not p.is_force_independent("open_jar", "untwist")
    assert p.to_dict() == small_dict()


# -- validation -------------------------------------------------------------------------------


def problems_of(d) -> list[str]:
    with pytest.raises(ProfileError) as info:
        Profile.from_dict(d, source="x.toml")
    assert info.value.source == "x.toml"
    assert "x.toml" in str(info.value)
    return info.value.problems


def test_unknown_actuation_located():
    d = small_dict()
    d["adl"][0]["subtask"][1]["actuation"]["touch"] = "grab"
    (msg,) = problems_of(d)
    assert msg == "adl.open_jar.subtask.untwist.actuation.touch: unknown actuation 'grab'"


def test_every_problem_reported_at_once():
    d = small_dict()
    d["safe_actuation"] = "panic"
    d["actuations"].append("hold")  # duplicate
    sub = d["adl"][0]["subtask"]
    del sub[1]["actuation"]["slipping"]
    sub[0]["actuation"] = "fly"
    sub.append({"name": "reach", "actuation": "hold"})  # duplicate sub-task
    d["adl"][0]["loop"][0]["min_repeats"] = 9
    d["adl"].append({"name": "empty_adl", "subtask": []})
    problems = problems_of(d)
    text = "\n".join(problems)
    assert "safe_actuation: 'panic' is not in the actuation vocabulary" in text
    assert "actuations[5]: duplicate actuation 'hold'" in text
    assert "adl.open_jar.subtask.untwist.actuation.slipping: missing force state" in text
    assert "adl.open_jar.subtask.reach.actuation: unknown actuation 'fly'" in text
    assert "adl.open_jar.subtask[4].name: duplicate sub-task 'reach'" in text
    assert "adl.open_jar.loop[0]: min_repeats 9 > max_repeats 4" in text
    assert "adl.empty_adl.subtask: an ADL needs at least two sub-tasks" in text
    assert len(problems) == 7


@pytest.mark.parametrize(
    ("mutate", "expected"),
    [
        (lambda d: d["adl"][0]["loop"].__setitem__(
            0, {"first": "place_cap", "last": "place_cap", "min_repeats": 1}), "no exit"),
        (lambda d: d["adl"][0]["loop"].__setitem__(
            0, {"first": "realign", "last": "untwist"}), "comes after last"),
        (lambda d: d["adl"][0]["loop"].append(
            {"first": "realign", "last": "place_cap", "max_repeats": 2}), "overlaps"),
        (lambda d: d["adl"][0]["loop"][0].__setitem__("first", "dance"),
         "unknown sub-task 'dance'"),
        (lambda d: d["adl"][0]["loop"][0].__setitem__("min_repeats", 0), "integer >= 1"),
        (lambda d: d["adl"][0]["loop"][0].__setitem__("max_repeats", 2.5), "integer >= 1"),
        (lambda d: d["adl"][0]["loop"][0].__setitem__("min_repeats", True), "integer >= 1"),
        (lambda d: d.__setitem__("adl", []), "non-empty array"),
        (lambda d: d.__setitem__("adl", {"name": "x"}), "non-empty array"),
        (lambda d: d.__setitem__("actuations", "hold"), "non-empty array"),
        (lambda d: d.__setitem__("name", 3), "name: must be a non-empty string"),
        (lambda d: d.__setitem__("colour", "red"), "unknown key 'colour'"),
        (lambda d: d["adl"].append(copy.deepcopy(d["adl"][0])), "duplicate ADL 'open_jar'"),
        (lambda d: d["adl"][0].__setitem__("name", "Open Jar"), "not snake_case"),
        (lambda d: d["adl"][0]["subtask"][1]["actuation"].__setitem__("squeeze", "hold"),
         "unknown force state 'squeeze'"),
        (lambda d: d["adl"][0]["subtask"][1].__setitem__("force_independent", True),
         "needs a single actuation string"),
        (lambda d: d["adl"][0]["subtask"][0].__setitem__("force_independent", False),
         "needs a table"),
        (lambda d: d["adl"][0]["subtask"][0].__setitem__("force_independent", "yes"),
         "true or false"),
        (lambda d: d["adl"][0]["subtask"][0].__setitem__("actuation", 7), "must be a string"),
        (lambda d: d["adl"][0]["subtask"][0].__setitem__("actuation", ["hold"]),
         "must be a string"),
        (lambda d: d["adl"][0]["subtask"][1]["hints"].__setitem__("motion", "moonwalk"),
         "unknown motion 'moonwalk'"),
        (lambda d: d["adl"][0]["subtask"][1]["hints"].__setitem__("grip", 2.0), "in [0, 1]"),
        (lambda d: d["adl"][0]["subtask"][1]["hints"].__setitem__("contact", 1), "true or false"),
        (lambda d: d["adl"][0]["subtask"][1]["hints"].__setitem__("extra", [1]), "hint values"),
        (lambda d: d["adl"][0]["subtask"].__setitem__(0, "reach"), "subtask[0]: must be a table"),
    ],
)
def test_validation_problems(mutate, expected):
    d = small_dict()
    mutate(d)
    assert any(expected in p for p in problems_of(d)), problems_of(d)


def test_unknown_hint_scalar_allowed():
    d = small_dict()
    d["adl"][0]["subtask"][1]["hints"]["wobble"] = 0.2
    p = Profile.from_dict(d)
    assert p.subtask_spec("open_jar", "untwist").hints["wobble"] == 0.2


def test_loads_rejects_bad_toml_and_files(tmp_path):
    with pytest.raises(ProfileError, match="invalid TOML"):
        Profile.loads('name = "x"\nname = "y"\n')
    with pytest.raises(ProfileError, match="UTF-8"):
        Profile.loads(b"\xff\xfe name")
    with pytest.raises(ProfileError, match="cannot read"):
        Profile.load(tmp_path / "missing.toml")
    with pytest.raises(ProfileError, match="must be a table"):
        Profile.from_dict(["not", "a", "dict"])
    assert issubclass(ProfileError, SharedControlError)


def test_a_utf8_byte_order_mark_is_accepted(paper, tmp_path):
    """Windows editors start UTF-8 files with a BOM, which TOML forbids; it carries nothing."""
    text = PAPER_PROFILE_PATH.read_bytes()
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + text)
    assert Profile.load(path) == paper
    assert Profile.loads("\ufeff" + text.decode("utf-8")) == paper
    # only at the start: a BOM elsewhere is still a TOML error
    with pytest.raises(ProfileError, match="invalid TOML"):
        Profile.loads(text.decode("utf-8") + '\n\ufeffx = "y"\n')


def test_pickle_and_deepcopy(paper):
    import pickle

    again = pickle.loads(pickle.dumps(paper))
    assert again == paper and again.source == paper.source
    assert copy.deepcopy(paper) == paper
    spec = paper.subtask_spec("open_jar", "untwist")
    assert pickle.loads(pickle.dumps(spec)) == spec


def test_readme_example_is_a_valid_profile():
    doc = (ROOT / "profiles" / "README.md").read_text("utf-8")
    block = doc.split("```toml\n", 1)[1].split("```", 1)[0]
    p = Profile.loads(block)
    assert p.subtasks("open_jar") == ("reach_jar", "untwist", "realign", "place_cap")
    assert p.loops("open_jar") == (Loop("untwist", "realign", 2, 6),)
    assert p.habitual_order("open_jar")[1:5] == ["untwist", "realign", "untwist", "realign"]


def test_shared_vocabulary_is_defined_once_in_data():
    import shared_control.data as data

    assert data.LABEL_SEP == "::"
    assert data.RELATIVE_ACTUATIONS == ("hold", "tighten_grip", "release")
    assert set(data.RELATIVE_ACTUATIONS) <= set(default_profile().actuations)
    assert data.FORCE_STATES == ("no_contact", "touch", "slipping", "gripping")
    # snake_case profile names can never contain the label separator
    with pytest.raises(ProfileError, match="snake_case"):
        d = small_dict()
        d["adl"][0]["subtask"][0]["name"] = "re::ach"
        Profile.from_dict(d)


# -- size limits and degenerate ADLs (issue 15, items 7 and 9) -------------------------------


def test_single_subtask_adl_is_rejected_naming_it():
    d = small_dict()
    d["adl"].append({"name": "wave", "subtask": [{"name": "wave", "actuation": "open_hand"}]})
    with pytest.raises(ProfileError, match=r"adl\.wave\.subtask: has a single sub-task"):
        Profile.from_dict(d)


def _timed(build):
    import time

    t0 = time.perf_counter()
    with pytest.raises(ProfileError) as info:
        build()
    assert time.perf_counter() - t0 < 2.0  # refused at once, nothing large is built
    return str(info.value)


@pytest.mark.parametrize("hi", [10**8, 101])
def test_huge_max_repeats_is_rejected(hi):
    d = small_dict()
    d["adl"][0]["loop"][0]["max_repeats"] = hi
    msg = _timed(lambda: Profile.from_dict(d))
    assert f"adl.open_jar.loop[0].max_repeats: {hi} repetitions, at most 100 allowed" in msg
    d["adl"][0]["loop"][0] = {"first": "untwist", "last": "realign", "min_repeats": 500}
    assert "min_repeats: 500 repetitions" in _timed(lambda: Profile.from_dict(d))


def test_too_many_subtasks_adls_actuations_are_rejected():
    from shared_control.data import PROFILE_LIMITS

    d = small_dict()
    subs = [{"name": f"s{i}", "actuation": "hold"} for i in range(10**5)]
    d["adl"][0]["subtask"] = subs
    d["adl"][0]["loop"] = []
    msg = _timed(lambda: Profile.from_dict(d))
    assert msg.endswith("adl.open_jar.subtask: 100000 sub-tasks, at most 100 allowed")
    d = small_dict()
    d["adl"] = d["adl"] * (PROFILE_LIMITS["adls"] + 1)
    assert "adl: 65 ADLs, at most 64 allowed" in _timed(lambda: Profile.from_dict(d))
    d = small_dict()
    d["actuations"] = d["actuations"] + [f"a{i}" for i in range(300)]
    assert "actuations: 305 actuations, at most 256" in _timed(lambda: Profile.from_dict(d))
    d = small_dict()
    d["adl"][0]["loop"] = d["adl"][0]["loop"] * 10**4
    assert "adl.open_jar.loop: 10000 loops" in _timed(lambda: Profile.from_dict(d))


def test_long_names_texts_and_hints_are_rejected():
    d = small_dict()
    d["adl"][0]["name"] = "a" * 65
    assert "has 65 characters, at most 64 allowed" in _timed(lambda: Profile.from_dict(d))
    d = small_dict()
    d["name"] = "x" * 2001
    assert "name: " in _timed(lambda: Profile.from_dict(d))
    d = small_dict()
    d["adl"][0]["description"] = "x" * 2001
    assert "adl.open_jar.description" in _timed(lambda: Profile.from_dict(d))
    d = small_dict()
    d["adl"][0]["subtask"][1]["hints"] = {f"h{i}": 1 for i in range(33)}
    assert "33 hints, at most 32" in _timed(lambda: Profile.from_dict(d))
    d = small_dict()
    d["adl"][0]["subtask"][1]["hints"] = {"duration_s": 1e9}
    assert "duration_s: must be a number of seconds in (0, 60]" in _timed(
        lambda: Profile.from_dict(d))
    d = small_dict()
    d["adl"][0]["subtask"][1]["hints"] = {"note": "n" * 5000}
    assert "hints.note" in _timed(lambda: Profile.from_dict(d))


def test_profile_text_over_the_size_limit_is_refused(tmp_path):
    big = tmp_path / "big.toml"
    big.write_bytes(b"# " + b"x" * 1_000_000 + b"\n")
    assert "larger than 1,000,000 bytes" in _timed(lambda: Profile.load(big))
    assert "larger than" in _timed(lambda: Profile.loads("#" * 1_000_001))


def test_open_ended_loop_stays_allowed():
    d = small_dict()
    del d["adl"][0]["loop"][0]["max_repeats"]
    p = Profile.from_dict(d)
    assert p.loops("open_jar")[0].max_repeats is None
    assert p.habitual_order("open_jar", {0: 150}).count("untwist") == 150


def test_rest_actuation_defaults_to_the_safe_one_and_round_trips(paper):
    assert paper.rest_actuation == "relax"
    small = Profile.from_dict(small_dict())
    assert small.rest_actuation == small.safe_actuation == "hold"
    assert "rest_actuation" not in small.to_dict()  # the file stays as written
    d = small_dict() | {"rest_actuation": "open_hand"}
    p = Profile.from_dict(d)
    assert p.rest_actuation == "open_hand"
    assert Profile.from_dict(p.to_dict()) == p and p.to_dict()["rest_actuation"] == "open_hand"
    for bad, why in (("clench", "not in the actuation vocabulary"), (3, "must be an actuation")):
        with pytest.raises(ProfileError, match=f"rest_actuation.*{why}"):
            Profile.from_dict(small_dict() | {"rest_actuation": bad})
