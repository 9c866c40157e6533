"""The plan model and the stability check as COMPAS / Rhino 8 CPython users call them."""

import json
from pathlib import Path

import mason
import pytest

ASSETS = Path(__file__).resolve().parents[2] / "assets" / "plans"


def block(x, y, z, size=(0.3, 0.2, 0.1)):
    return {"size_m": list(size), "position_m": [x, y, z]}


def compas_box(x, y, z, size=(0.3, 0.2, 0.1)):
    frame = {"point": [x, y, z], "xaxis": [1, 0, 0], "yaxis": [0, 1, 0]}
    return {
        "dtype": "compas.geometry/Box",
        "data": {"frame": frame, "xsize": size[0], "ysize": size[1], "zsize": size[2]},
        "guid": f"box-{x}-{z}",
    }


def test_plans_load_from_toml_and_json_alike():
    toml_plan = mason.load_plan(ASSETS / "default_wall.toml")
    assert len(toml_plan["steps"]) == 4
    again = mason.parse_plan(json.dumps(toml_plan))
    assert again == toml_plan
    assert len(mason.load_plan(ASSETS / "sample_wall.json")["steps"]) == 12


def test_bad_plans_name_the_step_and_the_field():
    bad = {"steps": [{"part": "box", "position_m": [0.8, 0, 0.05]}, {"part": "box", "position_m": [0.8, 0]}]}
    with pytest.raises(ValueError, match="position_m"):
        mason.parse_plan(json.dumps(bad))
    unknown = {"steps": [{"part": "arch", "position_m": [0.8, 0, 0.05]}]}
    with pytest.raises(ValueError, match="arch"):
        mason.parse_plan(json.dumps(unknown))
    with pytest.raises(ValueError, match="format `yaml`"):
        mason.parse_plan("steps: []", format="yaml")


def test_a_stack_stands_and_an_overhang_falls():
    stack = [block(0, 0, 0.05), block(0, 0, 0.15)]
    report = mason.settle({"blocks": stack}, seconds=2.0)
    assert report["stable"] and len(report["parts"]) == 2
    overhang = [block(0, 0, 0.05), block(0.25, 0, 0.15)]  # the top block's centre is 10 cm past the edge
    report = mason.settle(overhang, seconds=2.0)
    assert not report["stable"]
    assert report["first_movers"] == [1]


def test_compas_boxes_and_plan_files_are_structures():
    report = mason.settle([compas_box(0, 0, 0.05), compas_box(0, 0, 0.15)], seconds=1.0)
    assert report["stable"]
    wall = mason.settle(ASSETS / "sample_wall.json", seconds=1.0)
    assert wall["stable"] and len(wall["parts"]) == 12
    assert mason.settle(str(ASSETS / "default_wall.toml"), seconds=1.0)["stable"]


def test_sequence_finds_the_first_step_that_cannot_stand():
    order = [block(0, 0, 0.05), block(0.25, 0, 0.15), block(-0.25, 0, 0.15)]
    report = mason.sequence(order, seconds=1.0)
    assert not report["stable"]
    assert report["first_failure"] == 1


def test_bad_structures_say_what_is_wrong():
    with pytest.raises(ValueError, match="orientation"):
        mason.settle(
            [
                {
                    "size_m": [0.3, 0.2, 0.1],
                    "position_m": [0, 0, 0.05],
                    "orientation": {"w": 2, "x": 0, "y": 0, "z": 0},
                }
            ]
        )
    with pytest.raises(ValueError, match="JSON"):
        mason.settle("[{]")
    with pytest.raises(FileNotFoundError):
        mason.settle(Path("no/such/plan.json"))


def test_the_limits_of_every_entry_point_hold_in_python_too():
    # Issue 16: the same bounds as the CLI and the server (mason_model::limits). Issue 41: bad input
    # is a ValueError here too, as from the parsers (it was a RuntimeError).
    block = {"size_m": [0.3, 0.2, 0.1], "position_m": [0.5, 0, 0.05]}
    with pytest.raises(ValueError, match="2000 parts: at most 1000"):
        mason.settle([block] * 2000, seconds=1.0)
    with pytest.raises(ValueError, match="interpenetrate"):
        mason.settle([block] * 10, seconds=1.0)
    with pytest.raises(ValueError, match="density_kg_m3"):
        mason.settle([dict(block, density_kg_m3=1e30)], seconds=1.0)
    with pytest.raises(ValueError, match="seconds"):
        mason.settle([block], seconds=1e30)
    with pytest.raises(ValueError, match="below the ground"):
        mason.sequence([dict(block, position_m=[0.5, 0, -5.0])], seconds=1.0)


def test_the_robot_builds_the_default_wall_and_names_a_part_out_of_reach():
    wall = mason.load_plan(ASSETS / "default_wall.toml")
    far = dict(wall["steps"][0], position_m=[2.5, 0.0, 0.1])
    report = mason.build({"steps": wall["steps"] + [far]})
    assert report["steps_succeeded"] == 4 and not report["success"]
    assert report["steps"][4]["failure"]["reason"] == "unreachable"
    assert all(s["final_pose"] for s in report["steps"][:4])


def test_a_shuffled_wall_gets_a_build_order_and_a_floating_part_is_named():
    steps = mason.load_plan(ASSETS / "default_wall.toml")["steps"]
    shuffled = [steps[3], steps[0], steps[2], steps[1]]
    report = mason.order({"steps": shuffled})
    assert report["found"] and report["order"] == [1, 3, 0, 2]
    floating = dict(steps[0], position_m=[0.75, 0.6, 0.5])
    report = mason.order({"steps": steps + [floating]}, robot=False)
    assert not report["found"]
    assert [(u["part"], u["reason"]) for u in report["unplaceable"]] == [(4, "floating")]
