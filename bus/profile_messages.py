"""Wire messages of the profiles service: preferences, examples, requests and replies.

Every request is sent to ``tt/profiles/<user>/<operation>``; the user comes from the key, so
no message can name another user's data. A preference's value is typed
(:mod:`bus.preference_values`); the messages that carry one are at version
:data:`VALUES_VERSION`, the first with typed values.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

import msgspec

from bus.preference_values import PreferenceValue, check_kind, from_legacy
from bus.schema import DecodeFailure, Message, decode

PreferenceKind = Literal[
    "placement",  # where things go: Placement(subject, target)
    "favourite",  # Favourite(attribute="color", value="blue") or Favourite(object="teddy bear")
    "constraint",  # Constraint(rule=NoTouch | MaxHeight | KeepClear | NoStackOn | Careful)
    "handedness",  # Handedness(hand="left" | "right")
    "style",  # Style(verbosity="brief" | "detailed") or Style(tone="formal" | "casual")
    "name",  # Name(name="Sam")
    "confirmation",  # Confirmation(policy="always" | "never")
    "free_text",  # FreeText(text="...")
]
PREFERENCE_KINDS: tuple[str, ...] = PreferenceKind.__args__  # type: ignore[attr-defined]
Source = Literal["stated", "correction", "example", "inferred"]
MAX_KEY_CHARS = 256
MAX_WORDS_CHARS = 2000  # what is kept of the person's words (profiles.store keeps as many)
Confidence = Annotated[float, msgspec.Meta(ge=0.0, le=1.0)]  # checked on every decode
Key = Annotated[str, msgspec.Meta(max_length=MAX_KEY_CHARS)]
Words = Annotated[str, msgspec.Meta(max_length=MAX_WORDS_CHARS)]
OperationKind = Literal["add", "supersede", "remove"]
ExampleSource = Literal["seen", "corrected"]
VALUES_VERSION = 2  # version 1 of these messages carried untyped value dicts
EXPORT_FORMAT = 2  # format 1: values without their "kind" (bus.preference_values.from_legacy)


class Preference(Message):
    """One preference, active (``valid_to`` is None) or historical (superseded or removed)."""

    SCHEMA = "tt.Preference"
    VERSION = VALUES_VERSION

    id: int
    kind: PreferenceKind
    key: Key  # identity of the slot: a newer preference with the same key supersedes this one
    value: PreferenceValue  # its kind tag is ``kind``
    words: Words  # the person's own words
    source: Source
    confidence: Confidence
    valid_from: float  # unix seconds
    valid_to: float | None = None  # None while active
    superseded_by: int | None = None
    message_id: str = ""
    said_at: float = 0.0  # when the message was said (unix seconds)

    def __post_init__(self) -> None:
        check_kind(self.kind, self.value)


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
    VERSION = VALUES_VERSION

    op: OperationKind
    kind: PreferenceKind
    key: Key
    value: PreferenceValue | None = None  # None: a remove of whatever the key holds
    words: Words = ""
    confidence: Confidence = 1.0
    source: Source = "stated"

    def __post_init__(self) -> None:
        check_kind(self.kind, self.value)
        if self.value is None and self.op != "remove":
            raise ValueError(f"bad {self.op} operation for {self.key!r}: it needs a value")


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
    VERSION = VALUES_VERSION

    user: str
    preferences: list[Preference]
    examples: list[Example] = []


class ApplyRequest(Message):
    """A message the person said; the service extracts and applies its preference operations.

    ``operations`` applies explicit operations instead of extracting them from ``text``.
    """

    SCHEMA = "tt.ProfileApply"
    VERSION = VALUES_VERSION

    text: str = ""
    message_id: str = ""
    said_at: float = 0.0  # 0: now
    operations: list[Operation] | None = None
    examples: list[Example] = []
    dry_run: bool = False  # extract only: nothing is stored


class ApplyReply(Message):
    SCHEMA = "tt.ProfileApplied"
    VERSION = VALUES_VERSION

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
    VERSION = VALUES_VERSION

    preference: Preference
    score: float
    reasons: list[str]  # why it applies: "mentions red", "subject matches <obj_2>", ...


class RetrieveReply(Message):
    SCHEMA = "tt.ProfileRetrieved"
    VERSION = VALUES_VERSION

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
    VERSION = VALUES_VERSION

    user: str
    exported_at: float
    preferences: list[Preference]
    examples: list[Example]
    history: list[HistoryEntry]
    messages: list[str]
    format: int = EXPORT_FORMAT


def decode_export(payload: bytes) -> ProfileExport:
    """An export file of any format as today's :class:`ProfileExport`: a format-1 file's
    values are typed on the way in. Raises :class:`DecodeFailure` naming what was wrong."""
    try:
        document = msgspec.json.decode(payload)
    except msgspec.DecodeError:
        return decode(payload, ProfileExport)  # the schema's own "not valid JSON" failure
    written_as = document.get("format", 1) if isinstance(document, dict) else EXPORT_FORMAT
    if isinstance(written_as, int) and written_as < EXPORT_FORMAT:
        document = _typed_export(document)
        payload = msgspec.json.encode(document)
    return decode(payload, ProfileExport)


def _typed_export(document: dict[str, Any]) -> dict[str, Any]:
    preferences = document.get("preferences", [])
    for i, pref in enumerate(preferences if isinstance(preferences, list) else []):
        if isinstance(pref, dict) and isinstance(pref.get("value"), dict):
            try:
                value = from_legacy(str(pref.get("kind")), pref["value"])
            except ValueError as error:
                raise DecodeFailure(
                    ProfileExport.SCHEMA, f"$.preferences[{i}].value", pref["value"], str(error)
                ) from None
            pref["value"] = msgspec.to_builtins(value)
    return {**document, "format": EXPORT_FORMAT}


class ImportRequest(Message):
    SCHEMA = "tt.ProfileImport"
    VERSION = VALUES_VERSION
    MAX_BYTES = 32 * 1024 * 1024  # a whole profile's export, history included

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
