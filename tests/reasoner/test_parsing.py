import pytest

from services.reasoner.parsing import (
    AnswerError,
    clean_parts,
    extract_json,
    parse_object_names,
    parse_part_names,
    parse_selection,
)
from services.reasoner.prompts import load

PARTS = {"cake": ["frosting", "sponge"], "Plate": ["rim", "well"], "ruler": []}
GOOD = """reason: a plate's rim is thin and hard.
****
```json
{"target object": "cake", "target object info": {"target function part": "frosting"},
 "tool object": "plates", "tool object info": {"tool grasp part": "Rim", "tool action part": "rim"},
 "task type": "cut"}
```
****
Anything after the markers is ignored {"not": "this"}."""


def test_prompts_are_versioned_files_with_the_papers_text():
    assert "objects_on_table" in load("object_names")
    assert "forbidden words" in load("part_names")
    sel = load("tool_selection")
    assert '"task type"' in sel and "***" in sel and "target function part" in sel
    with pytest.raises(FileNotFoundError):
        load("tool_selection", "v9")


def test_selection_between_markers_with_fences_case_and_plural_tolerance():
    s = parse_selection(GOOD, PARTS)
    assert (s.target, s.target_part, s.tool, s.grasp_part, s.function_part, s.task_type) == (
        "cake",
        "frosting",
        "Plate",
        "rim",
        "rim",
        "cut",
    )
    assert "thin and hard" in s.reasoning


@pytest.mark.parametrize(
    ("answer", "needle"),
    [
        ("no json here", "no JSON"),
        ('****\n{"target object": "cake"\n****', "not closed"),
        (
            '****\n{"target object": "cake", "target object info": {"target function part": "frosting"}, '
            '"tool object": "hammer", "tool object info": {"tool grasp part": "handle", "tool action part": "head"}}\n****',
            "tool object 'hammer' is not one of",
        ),
        (
            '****\n{"target object": "cake", "target object info": {"target function part": "frosting"}, '
            '"tool object": "cake", "tool object info": {"tool grasp part": "sponge", "tool action part": "sponge"}}\n****',
            "different objects",
        ),
        (
            '****\n{"target object": "cake", "target object info": {"target function part": "frosting"}, '
            '"tool object": "plate", "tool object info": {"tool grasp part": "blade", "tool action part": "rim"}}\n****',
            "tool grasp part",
        ),
        ('****\n{"target object": "cake", "tool object": "plate"}\n****', "missing or invalid fields"),
        ("****\n{'single': 'quotes'}\n****", "malformed JSON"),
    ],
)
def test_invalid_answers_fail_with_a_reason(answer, needle):
    with pytest.raises(AnswerError, match=needle):
        parse_selection(answer, PARTS)


def test_an_indivisible_object_is_its_own_part():
    ans = (
        '****\n{"target object": "cake", "target object info": {"target function part": "frosting"}, '
        '"tool object": "ruler", "tool object info": {"tool grasp part": "ruler", "tool action part": "Ruler"}, '
        '"task type": "cut"}\n****'
    )
    s = parse_selection(ans, PARTS)
    assert s.grasp_part == "ruler" and s.function_part == "ruler"


def test_object_and_part_lists():
    assert parse_object_names('{"objects_on_table": ["cake", "plate", "Cake"]}') == ["cake", "plate"]
    with pytest.raises(AnswerError):
        parse_object_names('{"objects_on_table": []}')
    parts = parse_part_names(
        '{"pan": ["handle", "Rim", "cooking surface", "base", "outer wall", "handle", '
        '"very long descriptive phrase"]}',
        "pan",
    )
    assert parts == ["handle", "rim", "cooking surface"]
    with pytest.raises(AnswerError, match="not for"):
        parse_part_names('{"knife": ["blade"]}', "pan")
    assert clean_parts(["surface", "tip", "Tip"]) == ["tip"]
    assert extract_json('text ```json\n{"a": {"b": "}"}}\n``` tail', markers=False) == {"a": {"b": "}"}}
