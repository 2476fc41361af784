"""Parsing and validation of VLM answers: the JSON between ``***`` markers (code fences and trailing text
tolerated), pydantic schemas, and checks against the candidates. Nothing unvalidated is passed on: a
violation raises :class:`AnswerError`, whose message is what the model is re-asked with."""

from __future__ import annotations

import json
import re

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from services.common.errors import AnswerError
from services.common.vocab import TaskType, coarse_task

FORBIDDEN_PART_WORDS = {"body", "area", "wall", "edge", "surface", "base", "upper", "interior"}
ESTABLISHED_PART_NAMES = {"cooking surface"}


class Selection(BaseModel):
    """The validated tool and part selection; names are the candidates' own spelling."""

    model_config = ConfigDict(frozen=True)

    target: str
    target_part: str
    tool: str
    grasp_part: str
    function_part: str
    task_type: TaskType
    reasoning: str = ""


class Rejected(BaseModel):
    """An earlier attempt's choice that was checked and failed (the closed loop), with why: ``code``
    machine-readable (``no_grasp``, ``unreachable``, ``function_geometry``, ``no_motion_plan``…), ``reason``
    a sentence."""

    model_config = ConfigDict(frozen=True)

    tool: str
    grasp_part: str
    function_part: str
    code: str | None = None
    reason: str | None = None

    def same_choice(self, sel: Selection) -> bool:
        return (sel.tool, sel.grasp_part, sel.function_part) == (
            self.tool,
            self.grasp_part,
            self.function_part,
        )


class _RawSelection(BaseModel):
    model_config = ConfigDict(populate_by_name=True, extra="ignore")

    target_object: str = Field(alias="target object", min_length=1)
    target_info: dict[str, str] = Field(alias="target object info")
    tool_object: str = Field(alias="tool object", min_length=1)
    tool_info: dict[str, str] = Field(alias="tool object info")
    task_type: str = Field("other", alias="task type")


_FENCE = re.compile(r"```(?:json)?", re.I)


def extract_json(text: str, markers: bool = True) -> dict:
    """The JSON object in ``text``: between the first pair of ``***`` (or longer) marker lines when present,
    else the first balanced ``{…}``; code fences and trailing text are ignored."""
    if not isinstance(text, str) or not text.strip():
        raise AnswerError("the answer is empty")
    body = _FENCE.sub("", text)
    if markers:
        parts = re.split(r"^\s*\*{3,}\s*$", body, flags=re.M)
        if len(parts) >= 3:
            body = parts[1]
    start = body.find("{")
    if start < 0:
        raise AnswerError("no JSON object in the answer")
    depth, end, in_str, esc = 0, None, False, False
    for i, ch in enumerate(body[start:], start):
        if in_str:
            esc = ch == "\\" and not esc
            if ch == '"' and not esc:
                in_str = False
            continue
        if ch == '"':
            in_str = True
        elif ch == "{":
            depth += 1
        elif ch == "}":
            depth -= 1
            if depth == 0:
                end = i + 1
                break
    if end is None:
        raise AnswerError("the JSON object is not closed")
    try:
        obj = json.loads(body[start:end])
    except json.JSONDecodeError as exc:
        raise AnswerError(f"malformed JSON: {exc.msg} at position {exc.pos}") from None
    if not isinstance(obj, dict):
        raise AnswerError("the JSON value is not an object")
    return obj


def _forms(name: str) -> set[str]:
    """Lower-case, punctuation-free spellings of ``name`` and its plausible singulars."""
    n = re.sub(r"\s+", " ", re.sub(r"[^a-z0-9 ]+", " ", name.lower())).strip()
    out = {n}
    if n.endswith("ies") and len(n) > 4:
        out.add(n[:-3] + "y")
    if n.endswith("ves") and len(n) > 4:
        out.add(n[:-3] + "f")
    if n.endswith("es") and len(n) > 3:
        out.add(n[:-2])
    if n.endswith("s") and not n.endswith("ss") and len(n) > 2:
        out.add(n[:-1])
    return out


def match_name(name: str, candidates: list[str], what: str) -> str:
    """The candidate ``name`` refers to (case, spacing, punctuation and plural tolerant)."""
    key = _forms(name)
    for c in candidates:
        if _forms(c) & key:
            return c
    raise AnswerError(f"{what} {name!r} is not one of {candidates}")


def clean_parts(parts: list[str]) -> list[str]:
    """Unique part names of 1–2 words without the prompt's forbidden vague words (as the prompt asks)."""
    out: list[str] = []
    for p in parts:
        if not isinstance(p, str):
            continue
        q = re.sub(r"\s+", " ", p.strip().lower())
        words = q.split()
        if not words or len(words) > 2:
            continue
        if q not in ESTABLISHED_PART_NAMES and set(words) & FORBIDDEN_PART_WORDS:
            continue
        if q not in out:
            out.append(q)
    return out


def parse_object_names(text: str) -> list[str]:
    obj = extract_json(text, markers=False)
    names = obj.get("objects_on_table")
    if not isinstance(names, list) or not all(isinstance(n, str) and n.strip() for n in names):
        raise AnswerError('"objects_on_table" must be a list of object names')
    out: list[str] = []
    for n in names:
        n = n.strip()
        if not any(_forms(n) & _forms(o) for o in out):
            out.append(n)
    if not out:
        raise AnswerError("no objects listed")
    return out


def parse_part_names(text: str, object_name: str) -> list[str]:
    obj = extract_json(text, markers=False)
    if len(obj) != 1:
        raise AnswerError("expected exactly one object key with its list of parts")
    key, parts = next(iter(obj.items()))
    if not _forms(key) & _forms(object_name):
        raise AnswerError(f"parts were listed for {key!r}, not for {object_name!r}")
    if not isinstance(parts, list):
        raise AnswerError("the parts must be a list")
    return clean_parts(parts)


def parse_selection(text: str, object_parts: dict[str, list[str]]) -> Selection:
    """Validate a tool-selection answer against the object → parts candidates."""
    obj = extract_json(text)
    try:
        raw = _RawSelection.model_validate(obj)
    except ValidationError as exc:
        fields = ", ".join(".".join(str(x) for x in e["loc"]) for e in exc.errors())
        raise AnswerError(f"missing or invalid fields: {fields}") from None
    names = list(object_parts)
    target = match_name(raw.target_object, names, "target object")
    tool = match_name(raw.tool_object, names, "tool object")
    if target == tool:
        raise AnswerError("the tool and the target must be different objects")

    def part(obj_name: str, info: dict[str, str], key: str) -> str:
        value = next((v for k, v in info.items() if k.strip().lower() == key), None)
        if not value:
            raise AnswerError(f'missing "{key}" for {obj_name!r}')
        allowed = list(object_parts[obj_name]) or [obj_name]
        if _forms(value) & _forms(obj_name):  # the object itself (a ruler) is always a valid part
            return obj_name
        return match_name(value, allowed + [obj_name], f"{key} of {obj_name}")

    tt = raw.task_type.strip().lower()
    return Selection(
        target=target,
        target_part=part(target, raw.target_info, "target function part"),
        tool=tool,
        grasp_part=part(tool, raw.tool_info, "tool grasp part"),
        function_part=part(tool, raw.tool_info, "tool action part"),
        task_type=coarse_task(tt),
        reasoning=text.split("***")[0].replace("reason:", "").strip()[:2000],
    )
