"""Wire messages of the profiles service: preferences, examples, requests and replies.

Every request is sent to ``tt/profiles/<user>/<operation>``; the user comes from the key, so
no message can name another user's data.
"""

from __future__ import annotations

from typing import Any, Literal

from bus.schema import Message

PreferenceKind = Literal[
    "placement",  # where things go: {"subject": {...}, "target": {...}}
    "favourite",  # {"attribute": "color", "value": "blue"} or {"object": "teddy bear"}
    "constraint",  # {"type": "no_touch" | "max_height" | "keep_clear" | ..., ...}
    "handedness",  # {"hand": "left" | "right"}
    "style",  # {"verbosity": "brief" | "detailed"}
    "name",  # {"name": "Sam"}
    "confirmation",  # {"policy": "always" | "never"}
    "free_text",  # {"text": "..."}
]
PREFERENCE_KINDS: tuple[str, ...] = PreferenceKind.__args__  # type: ignore[attr-defined]
Source = Literal["stated", "correction", "example", "inferred"]
OperationKind = Literal["add", "supersede", "remove"]
ExampleSource = Literal["seen", "corrected"]


class Preference(Message):
    """One preference, active (``valid_to`` is None) or historical (superseded or removed)."""

    SCHEMA = "tt.Preference"

    id: int
    kind: PreferenceKind
    key: str  # identity of the slot: a newer preference with the same key supersedes this one
    value: dict[str, Any]
    words: str  # the person's own words
    source: Source
    confidence: float
    valid_from: float  # unix seconds
    valid_to: float | None = None  # None while active
    superseded_by: int | None = None
    message_id: str = ""
    said_at: float = 0.0  # when the message was said (unix seconds)


class Example(Message):
    """A placement seen or corrected: this object went to that place."""

    SCHEMA = "tt.Example"

    object: str
    place: str
    source: ExampleSource = "seen"
    message_id: str = ""
    at: float = 0.0


class Operation(Message):
    """What a message asks of the profile: add, supersede or remove one preference."""

    SCHEMA = "tt.Operation"

    op: OperationKind
    kind: PreferenceKind
    key: str
    value: dict[str, Any] = {}
    words: str = ""
    confidence: float = 1.0
    source: Source = "stated"


class HistoryEntry(Message):
    SCHEMA = "tt.HistoryEntry"

    at: float
    action: str  # "add" | "supersede" | "remove" | "example" | "import"
    preference_id: int | None = None
    detail: str = ""


class GetRequest(Message):
    SCHEMA = "tt.ProfileGet"

    history: bool = False  # also return superseded and removed preferences


class ProfileView(Message):
    """What ``get`` answers: the user's preferences and examples."""

    SCHEMA = "tt.ProfileView"

    user: str
    preferences: list[Preference]
    examples: list[Example] = []


class ApplyRequest(Message):
    """A message the person said; the service extracts and applies its preference operations.

    ``operations`` applies explicit operations instead of extracting them from ``text``.
    """

    SCHEMA = "tt.ProfileApply"

    text: str = ""
    message_id: str = ""
    said_at: float = 0.0  # 0: now
    operations: list[Operation] | None = None
    examples: list[Example] = []
    dry_run: bool = False  # extract only: nothing is stored


class ApplyReply(Message):
    SCHEMA = "tt.ProfileApplied"

    user: str
    operations: list[Operation]  # what was understood (and, unless dry_run, applied)
    changed: list[Preference]  # preferences created or closed by this message
    examples: int = 0


class SceneItem(Message):
    """An object in the scene, as retrieval needs it: a name plus what is known about it."""

    SCHEMA = "tt.SceneItem"

    name: str
    color: str = ""
    shape: str = ""
    category: str = ""


class RetrieveRequest(Message):
    SCHEMA = "tt.ProfileRetrieve"

    instruction: str
    scene: list[SceneItem] = []
    limit: int = 10


class Retrieved(Message):
    SCHEMA = "tt.Retrieved"

    preference: Preference
    score: float
    reasons: list[str]  # why it applies: "mentions red", "subject matches <obj_2>", ...


class RetrieveReply(Message):
    SCHEMA = "tt.ProfileRetrieved"

    user: str
    items: list[Retrieved]


class Scenario(Message):
    """Tidying from examples: where should each unseen object go?"""

    SCHEMA = "tt.TidyScenario"

    receptacles: list[str]
    seen_placements: list[list[str]]  # [[object, receptacle], ...]
    unseen_objects: list[str]


class Placements(Message):
    SCHEMA = "tt.TidyPlacements"

    placements: list[list[str]]  # [[object, receptacle], ...], one per unseen object


class InferRequest(Message):
    """Scenarios to answer. With ``use_profile`` the user's stored examples join the seen ones."""

    SCHEMA = "tt.ProfileInfer"

    scenarios: list[Scenario]
    use_profile: bool = False


class InferReply(Message):
    SCHEMA = "tt.ProfileInferred"

    answers: list[Placements]


class ExportRequest(Message):
    SCHEMA = "tt.ProfileExportRequest"


class ProfileExport(Message):
    """The whole profile of one user: every preference (history too), examples, messages."""

    SCHEMA = "tt.ProfileExport"

    user: str
    exported_at: float
    preferences: list[Preference]
    examples: list[Example]
    history: list[HistoryEntry]
    messages: list[str]
    format: int = 1


class ImportRequest(Message):
    SCHEMA = "tt.ProfileImport"

    profile: ProfileExport
    replace: bool = False  # erase the user's profile first


class ForgetRequest(Message):
    SCHEMA = "tt.ProfileForget"


class Counts(Message):
    """Rows written or deleted, by table."""

    SCHEMA = "tt.ProfileCounts"

    user: str
    rows: dict[str, int]


class ProfileChanged(Message):
    """Published on ``tt/profiles/<user>/changed`` after every write."""

    SCHEMA = "tt.ProfileChanged"

    user: str
    reason: str  # "apply" | "import" | "forget"
    preference_ids: list[int] = []
    at: float = 0.0
