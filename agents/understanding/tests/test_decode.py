"""decode() on sentences from issue 13, tagged by hand: what each span becomes."""

from __future__ import annotations

from agents.understanding.decode import decode
from agents.understanding.tags import TAGS, spans, words
from bus.request_messages import ObjectRef


def _tagged(text: str, roles: list[tuple[str, str]]) -> tuple[list[str], list[str]]:
    """Words and BIO tags from (words, role) chunks; role "O" for untagged words."""
    ws: list[str] = []
    tags: list[str] = []
    for chunk, role in roles:
        chunk_words = words(chunk)
        ws += chunk_words
        tags += [
            "O" if role == "O" else ("B-" if i == 0 else "I-") + role
            for i, _ in enumerate(chunk_words)
        ]
    assert ws == words(text)
    return ws, tags


def test_relative_placement_left_of() -> None:
    text = "put the blue triangle to the left of the red cylinder"
    ws, tags = _tagged(
        text,
        [
            ("put", "V.place"),
            ("the blue triangle", "SUBJ"),
            ("to the left of", "REL.left_of"),
            ("the red cylinder", "ANCHOR"),
        ],
    )
    request = decode(ws, tags, "instruction", None, text)
    (action,) = request.actions
    assert action.verb == "place"
    assert action.subject == ObjectRef(said="the blue triangle", color="blue", shape="triangle")
    assert action.target is not None and action.target.relation is not None
    assert action.target.relation.kind == "left_of"
    assert action.target.relation.anchor.color == "red"
    assert action.target.relation.anchor.shape == "cylinder"
    assert action.said == text


def test_tower_of_all_blocks() -> None:
    text = "stack all the blocks into one tower"
    ws, tags = _tagged(
        text, [("stack", "V.tower"), ("all the blocks", "SUBJ"), ("into one tower", "O")]
    )
    (action,) = decode(ws, tags, "instruction", None, text).actions
    assert action.verb == "tower"
    assert action.subject == ObjectRef(said="all the blocks", shape="block", every=True)
    assert action.target is None


def test_two_actions_with_then_and_a_one_reference() -> None:
    text = "put the red cube on the blue one and then move the green one to the top right"
    ws, tags = _tagged(
        text,
        [
            ("put", "V.stack"),
            ("the red cube", "SUBJ"),
            ("on", "O"),
            ("the blue one", "DEST"),
            ("and then", "O"),
            ("move", "V.place"),
            ("the green one", "SUBJ"),
            ("to", "O"),
            ("the top right", "REGION"),
        ],
    )
    first, second = decode(ws, tags, "instruction", None, text).actions
    assert (first.verb, first.subject.color, first.subject.shape) == ("stack", "red", "cube")  # type: ignore[union-attr]
    assert first.target is not None and first.target.object == ObjectRef(
        said="the blue one", color="blue"
    )
    assert first.said == "put the red cube on the blue one"
    assert (second.verb, second.subject.color) == ("place", "green")  # type: ignore[union-attr]
    assert second.target is not None and second.target.region == "top_right"


def test_ellipsis_pronoun_clause_and_reference_relation() -> None:
    text = "pick up the cube next to the bowl and put it in the bin without touching the red bar"
    ws, tags = _tagged(
        text,
        [
            ("pick up", "V.pick"),
            ("the cube", "SUBJ"),
            ("next to", "REL.next_to"),
            ("the bowl", "ANCHOR"),
            ("and", "O"),
            ("put", "V.place"),
            ("it", "SUBJ"),
            ("in", "O"),
            ("the bin", "DEST"),
            ("without touching", "CL.no_touch"),
            ("the red bar", "AVOID"),
        ],
    )
    request = decode(ws, tags, "instruction", None, text)
    pick, place = request.actions
    assert pick.target is None  # a relation after "pick up X" describes X
    assert pick.subject is not None and pick.subject.relation is not None
    assert pick.subject.said == "the cube next to the bowl"
    assert (pick.subject.relation.kind, pick.subject.relation.anchor.receptacle) == (
        "next_to",
        "bowl",
    )
    assert place.subject == ObjectRef(said="it", pronoun="it")
    assert place.target is not None and place.target.object is not None
    assert place.target.object.receptacle == "bin"
    (clause,) = request.clauses
    assert (clause.kind, clause.said) == ("no_touch", "without touching the red bar")
    assert clause.object is not None and (clause.object.color, clause.object.shape) == (
        "red",
        "bar",
    )


def test_greeting_before_a_question_and_ordinal_reference() -> None:
    text = "hey, what colour is the bar on the left?"
    ws, tags = _tagged(
        text, [("hey , what colour is", "O"), ("the bar on the left", "QOBJ"), ("?", "O")]
    )
    request = decode(ws, tags, "question", "color", text)
    assert request.actions == [] and request.question is not None
    assert request.question.kind == "color"
    obj = request.question.object
    assert obj is not None and (obj.shape, obj.ordinal, obj.ordinal_axis) == ("bar", 1, "left")


def test_preference_without_a_verb_and_regions() -> None:
    text = "I like red things in the upper left corner"
    ws, tags = _tagged(
        text,
        [("I like", "O"), ("red things", "SUBJ"), ("in", "O"), ("the upper left corner", "REGION")],
    )
    (action,) = decode(ws, tags, "preference", None, text).actions
    assert action.verb == "place" and action.target is not None
    assert action.target.region == "top_left"
    assert action.subject == ObjectRef(said="red things", color="red", every=True)


def test_typo_is_read_through_and_other_intents_carry_no_actions() -> None:
    text = "put the bleu cube in the crate"
    ws, tags = _tagged(
        text, [("put", "V.place"), ("the bleu cube", "SUBJ"), ("in", "O"), ("the crate", "DEST")]
    )
    (action,) = decode(ws, tags, "instruction", None, text).actions
    assert action.subject is not None and action.subject.color == "blue"
    assert decode(ws, tags, "thanks", None, text).actions == []
    text = "put the blu cubbe in the crate"  # texting's short spelling, and a typo
    ws, tags = _tagged(
        text, [("put", "V.place"), ("the blu cubbe", "SUBJ"), ("in", "O"), ("the crate", "DEST")]
    )
    (action,) = decode(ws, tags, "instruction", None, text).actions
    assert action.subject is not None
    assert (action.subject.color, action.subject.shape) == ("blue", "cube")


def test_ill_formed_tags_still_decode() -> None:
    """A model's I- with no B- before it opens a span rather than failing."""
    assert spans(["I-SUBJ", "I-SUBJ", "O", "I-DEST"]) == [("SUBJ", 0, 2), ("DEST", 3, 4)]
    assert TAGS[0] == "O" and len(TAGS) == len(set(TAGS))


def test_fronted_object_is_the_pronouns_subject() -> None:
    text = "the cube by the bowl, stick it on the tray"
    ws, tags = _tagged(
        text,
        [("the cube", "SUBJ"), ("by", "REL.next_to"), ("the bowl", "ANCHOR"), (",", "O"),
         ("stick", "V.place"), ("it", "SUBJ"), ("on", "O"), ("the tray", "DEST")],
    )  # fmt: skip
    (action,) = decode(ws, tags, "instruction", None, text).actions
    assert action.subject is not None and action.subject.shape == "cube"
    assert (
        action.subject.relation is not None and action.subject.relation.anchor.receptacle == "bowl"
    )
    assert action.said == "stick it on the tray"


def test_follow_up_takes_the_previous_verb_and_give_goes_to_the_person() -> None:
    text = "now the green one too"
    ws, tags = _tagged(text, [("now", "O"), ("the green one", "SUBJ"), ("too", "O")])
    (alone,) = decode(ws, tags, "instruction", None, text).actions
    (after_stack,) = decode(ws, tags, "instruction", None, text, previous_verb="stack").actions
    assert (alone.verb, after_stack.verb, after_stack.target) == ("place", "stack", None)
    text = "can I have the apple"
    ws, tags = _tagged(text, [("can i have", "V.give"), ("the apple", "SUBJ")])
    (give,) = decode(ws, tags, "instruction", None, text).actions
    assert give.target is not None and give.target.person


def test_question_said_leaves_out_the_greeting_and_an_id_is_an_entity() -> None:
    text = "hey there, where is <obj_2>? is it far?"
    ws, tags = _tagged(
        text, [("hey there , where is", "O"), ("<obj_2>", "QOBJ"), ("? is it far ?", "O")]
    )
    question = decode(ws, tags, "question", "where", text).question
    assert question is not None and question.said == "where is obj 2"
    assert question.object == ObjectRef(said="obj 2", entity=2)


def test_an_actions_said_keeps_its_particle() -> None:
    text = "pick the red cube up please"
    ws, tags = _tagged(text, [("pick", "V.pick"), ("the red cube", "SUBJ"), ("up please", "O")])
    (action,) = decode(ws, tags, "instruction", None, text).actions
    assert action.said == "pick the red cube up"


def test_a_constraint_split_over_spans_is_one_clause_and_two_objects_stay_two() -> None:
    text = "no more than two high please"
    ws, tags = _tagged(text, [("no more than", "CL.max_height"), ("two high", "CL.max_height"),
                              ("please", "O")])  # fmt: skip
    (clause,) = decode(ws, tags, "preference", None, text).clauses
    assert (clause.kind, clause.object) == ("max_height", None)
    assert clause.said == "no more than two high"

    text = "leave the phone alone"
    ws, tags = _tagged(
        text, [("leave", "CL.no_touch"), ("the phone", "AVOID"), ("alone", "CL.no_touch")]
    )
    (clause,) = decode(ws, tags, "preference", None, text).clauses
    assert clause.kind == "no_touch" and clause.object is not None
    assert clause.object.name == "phone"

    text = "don't touch the phone or the cup"
    ws, tags = _tagged(
        text, [("don't touch", "CL.no_touch"), ("the phone", "AVOID"), ("or", "O"),
               ("the cup", "AVOID")],
    )  # fmt: skip
    clauses = decode(ws, tags, "preference", None, text).clauses
    assert [c.object.name for c in clauses if c.object is not None] == ["phone", "cup"]


def test_on_a_receptacle_is_into_it_whatever_verb_the_tagger_read() -> None:
    text = "pop the green cube on the tray"
    ws, tags = _tagged(text, [("pop", "V.stack"), ("the green cube", "SUBJ"), ("on", "O"),
                              ("the tray", "DEST")])  # fmt: skip
    (action,) = decode(ws, tags, "instruction", None, text).actions
    assert action.verb == "place"  # the guide: on a receptacle is place, onto an object stack
    assert action.target is not None and action.target.object is not None
    assert action.target.object.receptacle == "tray"
    text = "pop the green cube on the red one"
    ws, tags = _tagged(text, [("pop", "V.stack"), ("the green cube", "SUBJ"), ("on", "O"),
                              ("the red one", "DEST")])  # fmt: skip
    assert decode(ws, tags, "instruction", None, text).actions[0].verb == "stack"


def test_what_a_no_touch_clause_names_is_its_object_even_tagged_as_a_subject() -> None:
    text = "move the apple left, but do not touch the mug"
    ws, tags = _tagged(
        text, [("move", "V.place"), ("the apple", "SUBJ"), ("left", "REGION"),
               (", but do not", "O"), ("touch", "CL.no_touch"), ("the mug", "SUBJ")],
    )  # fmt: skip
    request = decode(ws, tags, "instruction", None, text)
    assert [a.subject.name for a in request.actions if a.subject] == ["apple"]  # one action
    (clause,) = request.clauses
    assert clause.kind == "no_touch" and clause.object is not None
    assert clause.object.name == "cup"


def test_a_questions_object_is_asked_before_its_question_mark() -> None:
    text = "what colour is the small bar? the light in here is bad"
    ws, tags = _tagged(
        text, [("what colour is", "O"), ("the small bar", "QOBJ"), ("?", "O"),
               ("the light", "QOBJ"), ("in here is bad", "O")],
    )  # fmt: skip
    question = decode(ws, tags, "question", "color", text).question
    assert question is not None and question.object is not None
    assert (question.object.shape, question.object.size) == ("bar", "small")


def test_a_count_question_counts_a_group() -> None:
    text = "how many green ones?"
    ws, tags = _tagged(text, [("how many", "O"), ("green ones", "QOBJ"), ("?", "O")])
    question = decode(ws, tags, "question", "count", text).question
    assert question is not None and question.object is not None
    assert (question.object.color, question.object.every) == ("green", True)
    text = "how many blue?"
    ws, tags = _tagged(text, [("how many", "O"), ("blue", "QOBJ"), ("?", "O")])
    question = decode(ws, tags, "question", "count", text).question
    assert question is not None and question.object is not None and question.object.every


def test_a_span_of_symbols_alone_is_no_object() -> None:
    text = "🤖 !!"
    ws = words(text)
    request = decode(ws, ["B-SUBJ", "O", "O"], "instruction", None, text)
    assert request.actions == []  # not an action on an object described by nothing


def test_that_after_its_noun_is_a_relative_pronoun_not_a_reference() -> None:
    """ "the cube that is next to the bowl": "that" opens what describes the cube; it does
    not point back at an earlier object as "that one" or "move that" do."""
    text = "move the cube that is next to the bowl onto the tray"
    ws, tags = _tagged(
        text,
        [
            ("move", "V.place"),
            ("the cube that", "SUBJ"),
            ("is", "O"),
            ("next to", "REL.next_to"),
            ("the bowl", "ANCHOR"),
            ("onto", "O"),
            ("the tray", "DEST"),
        ],
    )
    (action,) = decode(ws, tags, "instruction", None, text).actions
    assert action.subject is not None
    assert action.subject.shape == "cube" and action.subject.pronoun is None
    assert action.subject.relation is not None and action.subject.relation.kind == "next_to"
    (that,) = decode(
        ["move", "that"], ["B-V.place", "B-SUBJ"], "instruction", None, "move that"
    ).actions
    assert that.subject is not None and that.subject.pronoun == "that"


def test_a_name_before_a_name_modifies_it() -> None:
    """English compounds are head-final: "rubber" alone is an eraser, but a "rubber ducky"
    is a duck and a "pencil eraser" an eraser; two names apart stay the first's."""
    for said, name in (("rubber ducky", "rubber duck"), ("pencil eraser", "eraser"),
                       ("rubber", "eraser")):  # fmt: skip
        text = f"put the {said} in the bin"
        ws, tags = _tagged(
            text, [("put", "V.place"), (f"the {said}", "SUBJ"), ("in", "O"), ("the bin", "DEST")]
        )
        (action,) = decode(ws, tags, "instruction", None, text).actions
        assert action.subject is not None and action.subject.name == name, said


def test_a_side_before_what_describes_an_object_is_the_extreme_one() -> None:
    """ "the left red block" is the leftmost red block, as "the red block on the left" is;
    "left" that stands before no description ("the one that's left") is not a side."""
    for said, axis in (("the left red block", "left"), ("the front cylinder", "front"),
                       ("the right one", "right"), ("the block that's left", "none")):  # fmt: skip
        text = f"pick up {said}"
        ws, tags = _tagged(text, [("pick up", "V.pick"), (said, "SUBJ")])
        (action,) = decode(ws, tags, "instruction", None, text).actions
        assert action.subject is not None and action.subject.ordinal_axis == axis, said
        assert action.subject.ordinal == (None if axis == "none" else 1), said
