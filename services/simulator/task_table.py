"""Ground truth per task type: valid targets, acceptable tools and the parts involved.

This table is the answer key of the benchmarks (the knowledge reasoner must never read it). For each
task: ``targets`` maps a target category to its function part (p_B); ``tools`` maps an acceptable tool
category to (grasp part p_G, function part p_A). Unusual tools are deliberate: a plate can cut a cake,
a book can pound a peg, a ruler can sweep a block.

Instruction templates hold ``{target}``; the last template of each task is held out (a paraphrase
split kept out of any tuning, for the reasoner benchmark).
"""

from __future__ import annotations

from dataclasses import dataclass

from services.common.vocab import PLANNED_TASKS
from services.simulator.objects import CATEGORIES

CORE_TASKS = PLANNED_TASKS


@dataclass(frozen=True)
class ToolUse:
    grasp_part: str
    function_part: str


@dataclass(frozen=True)
class TaskSpec:
    name: str
    targets: dict[str, str]
    tools: dict[str, ToolUse]
    templates: tuple[str, ...]

    @property
    def held_out_templates(self) -> tuple[int, ...]:
        return (len(self.templates) - 1,)


def _t(**kw: tuple[str, str]) -> dict[str, ToolUse]:
    return {k.replace("_", " "): ToolUse(*v) for k, v in kw.items()}


TASKS: dict[str, TaskSpec] = {
    t.name: t
    for t in [
        TaskSpec(
            "pound",
            {"peg": "head", "nail": "head"},
            _t(
                hammer=("handle", "head"),
                mallet=("handle", "head"),
                wrench=("handle", "jaw"),
                book=("spine", "cover"),
                brick=("brick", "brick"),
                rolling_pin=("handle", "roller"),
                pan=("handle", "cooking surface"),
                block=("block", "block"),
            ),
            (
                "pound the {target}",
                "hammer the {target} down",
                "drive the {target} in with something hard",
                "knock the {target} into place",
                "hit the {target} on its head",
                "tap the {target} down firmly",
            ),
        ),
        TaskSpec(
            "cut",
            {"cake": "frosting", "bread": "crust", "dough": "dough"},
            _t(
                knife=("handle", "blade"),
                cleaver=("handle", "blade"),
                spatula=("handle", "blade"),
                plate=("rim", "rim"),
                ruler=("ruler", "ruler"),
                trowel=("handle", "blade"),
            ),
            (
                "cut the {target}",
                "slice the {target}",
                "cut the {target} in half",
                "divide the {target} into two pieces",
                "use something to cut the {target}",
                "split the {target} with a sharp edge",
            ),
        ),
        TaskSpec(
            "lift",
            {
                "mug": "handle",
                "basket": "handle",
                "bucket": "handle",
                "kettle": "handle",
                "ring": "ring",
                "teapot": "handle",
                "pot": "handle",
            },
            _t(
                stick=("stick", "stick"),
                chopstick=("chopstick", "chopstick"),
                screwdriver=("handle", "shaft"),
                hook=("shaft", "tip"),
                ruler=("ruler", "ruler"),
                pen=("barrel", "barrel"),
                spoon=("bowl", "handle"),
            ),
            (
                "lift the {target}",
                "pick up the {target} using a tool through its handle",
                "raise the {target}",
                "hook the {target} and lift it",
                "lift the {target} off the table",
                "hoist the {target} with a thin rod",
            ),
        ),
        TaskSpec(
            "sweep",
            {"ball": "ball", "block": "block", "sponge": "sponge"},
            _t(
                broom=("handle", "bristles"),
                brush=("handle", "bristles"),
                dustpan=("handle", "lip"),
                ruler=("ruler", "ruler"),
                spatula=("handle", "blade"),
                book=("spine", "cover"),
            ),
            (
                "sweep the {target} to the left",
                "push the {target} aside",
                "sweep the {target} across the table",
                "brush the {target} away",
                "move the {target} by sweeping it",
                "slide the {target} over",
            ),
        ),
        TaskSpec(
            "pour",
            {"bowl": "rim", "cup": "rim", "mug": "rim", "bucket": "rim", "funnel": "mouth", "pot": "rim"},
            _t(
                kettle=("handle", "spout"),
                teapot=("handle", "spout"),
                bottle=("label", "neck"),
                mug=("handle", "rim"),
                cup=("sleeve", "rim"),
                ladle=("handle", "bowl"),
                pan=("handle", "rim"),
                scoop=("handle", "bowl"),
            ),
            (
                "pour water into the {target}",
                "fill the {target}",
                "pour something into the {target}",
                "top up the {target}",
                "pour into the {target}",
                "empty a container into the {target}",
            ),
        ),
        TaskSpec(
            "scoop",
            {"dough": "dough", "cake": "sponge"},
            _t(
                spoon=("handle", "bowl"),
                ladle=("handle", "bowl"),
                scoop=("handle", "bowl"),
                trowel=("handle", "blade"),
                spatula=("handle", "blade"),
            ),
            (
                "scoop some {target}",
                "take a scoop of the {target}",
                "scoop out part of the {target}",
                "dig a spoonful out of the {target}",
            ),
        ),
        TaskSpec(
            "stir",
            {"bowl": "belly", "pot": "belly", "mug": "belly", "cup": "belly"},
            _t(
                spoon=("handle", "bowl"),
                chopstick=("chopstick", "chopstick"),
                stick=("stick", "stick"),
                whisk=("handle", "wires"),
                ladle=("handle", "bowl"),
                fork=("handle", "tines"),
            ),
            (
                "stir the {target}",
                "mix what is in the {target}",
                "stir the contents of the {target}",
                "give the {target} a stir",
            ),
        ),
        TaskSpec(
            "poke",
            {"dough": "dough", "cake": "frosting", "sponge": "sponge", "bread": "crust"},
            _t(
                chopstick=("chopstick", "chopstick"),
                stick=("stick", "stick"),
                pen=("barrel", "tip"),
                screwdriver=("handle", "tip"),
                fork=("handle", "tines"),
                tongs=("arm", "tip"),
            ),
            (
                "poke the {target}",
                "poke a hole in the {target}",
                "prod the {target}",
                "test the {target} by poking it",
            ),
        ),
        TaskSpec(
            "press",
            {"dough": "dough", "bread": "crust", "sponge": "sponge"},
            _t(
                rolling_pin=("handle", "roller"),
                book=("spine", "cover"),
                plate=("rim", "well"),
                block=("block", "block"),
                brick=("brick", "brick"),
                pan=("handle", "cooking surface"),
            ),
            (
                "flatten the {target}",
                "press the {target} down",
                "squash the {target} flat",
                "press down on the {target}",
            ),
        ),
        TaskSpec(
            "spread",
            {"bread": "crust", "cake": "frosting"},
            _t(
                knife=("handle", "blade"),
                spatula=("handle", "blade"),
                spoon=("handle", "bowl"),
                trowel=("handle", "blade"),
                ruler=("ruler", "ruler"),
            ),
            (
                "spread butter on the {target}",
                "spread jam over the {target}",
                "smooth the top of the {target}",
                "spread something evenly on the {target}",
            ),
        ),
        TaskSpec(
            "pry",
            {"jar": "lid", "can": "lid", "box": "lid"},
            _t(
                screwdriver=("handle", "tip"),
                knife=("handle", "blade"),
                spoon=("handle", "bowl"),
                trowel=("handle", "blade"),
            ),
            (
                "pry open the {target}",
                "lever the lid off the {target}",
                "open the {target} by prying its lid",
                "pop the lid of the {target}",
            ),
        ),
    ]
}

TOOL_CATEGORIES: tuple[str, ...] = tuple(sorted({c for t in TASKS.values() for c in t.tools}))


def get_task(name: str) -> TaskSpec:
    """The task called ``name`` or a KeyError listing the known ones."""
    try:
        return TASKS[name]
    except KeyError:
        raise KeyError(f"unknown task {name!r}; known tasks: {', '.join(TASKS)}") from None


def check_table() -> None:
    """Raise if the table names a category or a part the object library does not have."""
    for task in TASKS.values():
        for cat, part in task.targets.items():
            CATEGORIES[cat].part(part)
        for cat, use in task.tools.items():
            CATEGORIES[cat].part(use.grasp_part)
            CATEGORIES[cat].part(use.function_part)
