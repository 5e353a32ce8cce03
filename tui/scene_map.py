"""A top-down map of the table drawn from an observation, in terminal cells.

+y (the table's top) is up on screen, +x is right. Each object is one glyph in its own
colour (■ cube, ● cylinder, ▲ triangle, ▬ bar, the first letter of a household object,
▭ for a bin or tray); a stack shows its top object and its height; ✚ is the gripper.
"""

from __future__ import annotations

from rich.text import Text

from bus.sim_messages import ObjectState, Observation

TABLE_HALF_X = 0.40  # the world's table (sim_host.constants), metres
TABLE_HALF_Y = 0.30
GLYPHS = {"cube": "■", "cylinder": "●", "triangle": "▲", "bar": "▬"}
RECEPTACLE_GLYPH = "▭"
GRIPPER_GLYPH = "✚"
STYLES = {  # the sim's palette (sim_host/catalog.py COLORS), as terminal colours
    "red": "bold #d91f1f",
    "green": "bold #26a633",
    "blue": "bold #4d6bff",
    "yellow": "bold #f2d91a",
    "white": "bold #f2f2f2",
    "black": "bold #6b6b6b",
    "purple": "bold #8c33b3",
    "orange": "bold #fa8014",
    "pink": "bold #f28cb3",
    "brown": "bold #804d26",
    "gray": "bold #8c8c94",
}
EMPTY = "·"


def glyph(o: ObjectState) -> str:
    if o.kind == "receptacle":
        return RECEPTACLE_GLYPH
    if o.kind == "block":
        return GLYPHS.get(o.shape, "■")
    return (o.name[:1] or "?").upper()


def style(o: ObjectState) -> str:
    return STYLES.get(o.color, "bold")


def cell(x: float, y: float, width: int, height: int) -> tuple[int, int]:
    """Table coordinates → (column, row) of the map, clamped to the map."""
    col = round((x + TABLE_HALF_X) / (2 * TABLE_HALF_X) * (width - 1))
    row = round((TABLE_HALF_Y - y) / (2 * TABLE_HALF_Y) * (height - 1))
    return min(max(col, 0), width - 1), min(max(row, 0), height - 1)


def height_of(obs: Observation, o: ObjectState) -> int:
    by_id = {x.id: x for x in obs.objects}
    h, seen = 1, {o.id}
    while o.resting_on is not None and o.resting_on in by_id and o.resting_on not in seen:
        o = by_id[o.resting_on]
        seen.add(o.id)
        h += 1 if o.kind != "receptacle" else 0
    return h


def render_map(obs: Observation | None, width: int = 36, height: int = 9) -> Text:
    """The map as ``height`` lines of ``width`` cells (a blank table without an observation)."""
    grid: list[list[tuple[str, str]]] = [[(EMPTY, "grey30")] * width for _ in range(height)]
    if obs is not None:
        # lowest first, so the top of a stack is what shows
        for o in sorted(obs.objects, key=lambda o: (o.kind != "receptacle", o.position[2])):
            if o.in_gripper:
                continue
            col, row = cell(o.position[0], o.position[1], width, height)
            grid[row][col] = (glyph(o), style(o))
            h = height_of(obs, o)
            if h > 1 and col + 1 < width:
                grid[row][col + 1] = (str(h), "bold")
        gx, gy, _ = obs.gripper.position
        col, row = cell(gx, gy, width, height)
        held = next((o for o in obs.objects if o.in_gripper), None)
        if held is not None:  # what it holds, on the gripper's colour
            grid[row][col] = (glyph(held), f"{style(held)} on dark_cyan")
        elif grid[row][col][0] == EMPTY:
            grid[row][col] = (GRIPPER_GLYPH, "bold cyan")
        else:  # the gripper is over an object: show the object, marked
            grid[row][col] = (grid[row][col][0], f"{grid[row][col][1]} on dark_cyan")
    text = Text()
    for r, line in enumerate(grid):
        for ch, st in line:
            text.append(ch, st)
        if r < height - 1:
            text.append("\n")
    return text


def legend(obs: Observation | None) -> Text:
    """Each object's glyph, id and what it is, in as few lines as the panel allows: "■1 red
    cube"; "held" or "on 2" where it is not on the table."""
    if obs is None:
        return Text("no scene yet", style="dim")
    text = Text()
    for i, o in enumerate(sorted(obs.objects, key=lambda o: o.id)):
        if i:
            text.append("  ")
        text.append(glyph(o), style(o))
        what = f"{o.color} {o.shape}" if o.kind != "object" else o.name
        on = " held" if o.in_gripper else f" on {o.resting_on}" if o.resting_on else ""
        text.append(f"{o.id} {what}{on}")
    return text
