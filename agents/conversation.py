"""One person's conversation: each message is a turn that streams events and ends with a
:class:`TurnSummary`. Holds what the next turn needs: a pending question (which object?
go ahead?), the last episode (for "why?" and corrections) and the last object named."""

from __future__ import annotations

import dataclasses
import json
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import msgspec

from agents import explain
from agents.compose import Cannot, Clarify, Composition, Context, Placed, compose, undo
from agents.executor import EpisodeRecord, Executor
from agents.grounding import ground
from agents.preferences import Profile
from agents.questions import answer_request
from agents.understanding.reader import Reader
from agents.waiting import PARTS, RobotTurns, Stopped, WaitFor, call_waiting
from bus.assistant_messages import AssistantEvent, ChatMessage, Citation, TurnSummary
from bus.model_client import ModelClient
from bus.profile_messages import Preference, SceneItem
from bus.profiles_client import ProfilesClient
from bus.request_messages import Request
from bus.rpc import RequestFailed, ServiceUnavailable
from bus.sim_client import SIM_SERVICE, SimClient
from bus.sim_messages import ObjectState, Observation

RETRIEVE_LIMIT = 20
POLICY_KINDS = frozenset({"confirmation", "style", "name", "favourite", "constraint"})
HELP = """I can move things on the table and remember how you like them.

- **Instructions**: "put the red block on the blue one", "pick up the apple",
  "put the green cube in the top left corner", "tidy up", "sort the blocks by colour into corners",
  "stack all the blocks into one tower", "grab the red one and put it in the bin, then
  move the blue one to the top right"
- **Follow-ups**: "now the green one too", "put the other one on it", "undo that"
- **Preferences**: "I like red things in the top left corner", "fruit goes in the blue bin",
  "my favourite colour is green", "never stack more than two high", "always ask before you move"
- **Then**: "put the red block where I like it", "put my favourite block on the yellow one"
- **Corrections** after a job: "no, reds go bottom right" (I update what I know and redo it)
- **Questions**: "what do you see?", "what colour is the cube?", "why did you do that?",
  "what do you know about me?"
- **Your data**: "export my profile", "forget me"; "stop" cancels what I'm doing."""


@dataclass
class Pending:
    kind: str  # "clarification" | "confirmation" | "forget"
    request: Request | None = None
    role: str = ""
    candidates: list[ObjectState] = field(default_factory=list)
    context: Context = field(default_factory=Context)
    composition: Composition | None = None
    profile: Profile | None = None  # the policies the job was composed under


@dataclass
class Episode:
    request: Request
    composition: Composition
    record: EpisodeRecord
    explanation: str
    context: Context  # what the dialogue knew, and the answers to clarifying questions


class Turn:
    """Numbers and publishes one turn's events, and collects its summary."""

    def __init__(self, user: str, message: ChatMessage, publish: Callable[[AssistantEvent], None]):
        self.publish = publish
        self.started = time.monotonic()
        self.seq = 0
        self.summary = TurnSummary(user=user, message_id=message.message_id, reply="", intent="")

    def emit(self, kind: str, **fields) -> None:
        event = AssistantEvent(
            user=self.summary.user,
            message_id=self.summary.message_id,
            seq=self.seq,
            kind=kind,
            at=time.time(),
            **fields,
        )
        self.seq += 1
        self.publish(event)

    def say(self, text: str) -> None:
        self.summary.reply = f"{self.summary.reply}\n\n{text}".strip()
        self.emit("reply", text=text)

    def finish(self) -> TurnSummary:
        self.summary.elapsed_s = round(time.monotonic() - self.started, 3)
        self.emit("done", summary=self.summary)
        return self.summary


def citation(p: Preference) -> Citation:
    return Citation(id=p.id, text=p.words, source=p.source, said_at=p.said_at or p.valid_from)


class Conversation:
    def __init__(
        self,
        user: str,
        session,
        publish: Callable[[AssistantEvent], None],
        wait_for: WaitFor,
        starting: Callable[[], tuple[list[str], float]],
        reader: Reader,
        robots: RobotTurns | None = None,
    ) -> None:
        self.user = user
        self.robots = robots or RobotTurns()  # the process's one, shared by every user
        self._release_robot: Callable[[], None] | None = None  # held by the running turn
        self.reader = reader  # the process's one understanding model
        self.session = session
        self.publish = publish
        self.wait_for = wait_for
        self.starting = starting  # roles not up yet while the stack starts, time left
        self.model = ModelClient(session)
        self.profiles = ProfilesClient(session, user)
        self.cancel = threading.Event()
        self.pending: Pending | None = None
        self.last_episode: Episode | None = None
        self.last_object: int | None = None  # what "it" means
        self.placed: Placed | None = None  # where the last job put things ("there too")
        self.last_verb: str | None = None  # for a follow-up without one ("the green one too")
        self.interrupted = False

    # --- the turn ---------------------------------------------------------------------------
    def begin(self) -> None:
        """Before a turn: whether a "stop" already ended the job before it, and a fresh
        cancel for this one (the worker calls it under the lock its cancels take)."""
        self.interrupted = self.cancel.is_set()  # this message's "stop" already ended a job
        self.cancel.clear()

    def handle(self, message: ChatMessage) -> TurnSummary:
        """One turn, after ``begin``."""
        turn = Turn(self.user, message, self.publish)
        turn.emit("received", text=message.text)
        self._await_startup(turn)
        try:
            self._dispatch(turn, message)
        except ServiceUnavailable as error:
            turn.summary.intent = turn.summary.intent or "error"
            turn.emit("error", text=str(error))
            turn.say(
                f"Sorry: {_part(error)} is not available right now ({error}). "
                "Try again when it's back; `tabletalk doctor` shows what is running."
            )
        except RequestFailed as error:
            turn.emit("error", text=str(error))
            turn.say(f"Sorry, that didn't work: {error}")
        except Stopped as stop:  # cancelled (or a service gone) before a job began
            turn.say(f"Stopped: {stop}.")
        except Exception as error:  # a bug must not end the conversation
            turn.emit("error", text=f"{type(error).__name__}: {error}")
            turn.say(
                f"Sorry, something went wrong on my side ({type(error).__name__}: {error}). "
                "I'm still here."
            )
        finally:
            if self._release_robot is not None:
                self._release_robot()
                self._release_robot = None
        return turn.finish()

    def cancelled_before_start(self, message: ChatMessage) -> TurnSummary:
        """The turn of a message its sender cancelled while it waited in the queue."""
        turn = Turn(self.user, message, self.publish)
        turn.summary.intent = "cancel"
        turn.say(f'Cancelled before I started on "{message.text}".')
        return turn.finish()

    def _take_robot(self, turn: Turn, message: ChatMessage) -> None:
        """Hold the message's robot for the rest of this turn (once per turn)."""
        if self._release_robot is None:
            self._release_robot = self.robots.hold(message.robot, turn.emit, self.cancel)

    def _await_startup(self, turn: Turn) -> None:
        """A message that arrives while the stack is still starting waits for the services
        it uses, rather than going without preferences or failing on a model still loading."""
        missing, left = self.starting()
        if not missing:
            return
        parts = ", ".join(PARTS[r] for r in missing)
        turn.emit("status", text=f"Waiting for the {parts} to start …")
        deadline = time.monotonic() + left
        for role in missing:
            self.wait_for(role, max(0.0, deadline - time.monotonic()))

    def _dispatch(self, turn: Turn, message: ChatMessage) -> None:
        if not message.text.strip():
            turn.summary.intent = "empty"
            turn.say('Say something, or "help" to see what I can do.')
            return
        request = self.reader.read(message.text, self.last_verb)  # the one reading
        turn.summary.understood_by = request.by
        intent = request.intent
        pending = self.pending
        answering = pending and pending.kind == "clarification" and intent not in ("cancel", "help")
        if answering and self._answer_clarification(turn, message, request, pending):
            return
        if pending and intent in ("confirm", "deny"):
            self.pending = None
            turn.summary.intent = intent
            turn.emit("intent", text=intent)
            if intent == "deny":
                turn.say("OK, I won't.")
            elif pending.kind == "forget":
                self._forget(turn)
            elif pending.composition is not None and pending.request is not None:
                self._execute(
                    turn, message, pending.request, pending.composition, pending.profile,
                    pending.context,
                )  # fmt: skip
            return
        self.pending = None
        if intent == "correction" and self.last_episode is None:
            intent = "preference"  # nothing was done to correct: it says how things should be
        if intent in ("preference", "unknown") or (intent == "instruction" and not request.actions):
            # an instruction with nothing to do ("never stack more than two high") may be a
            # standing rule: the profiles' extraction has the say, as for an unknown
            self._preference_or_unknown(turn, message, intent)
            return
        turn.summary.intent = intent
        turn.emit("intent", text=intent)
        handler = {
            "help": lambda: turn.say(HELP),
            "cancel": lambda: turn.say(
                "Stopped."
                if self.interrupted
                else "OK, dropped that."
                if pending
                else "Nothing to stop."
            ),
            "confirm": lambda: turn.say("There's nothing waiting for a yes right now."),
            "deny": lambda: turn.say("OK."),
            "greeting": lambda: turn.say(self._greeting()),
            "thanks": lambda: turn.say("You're welcome."),
            "forget": lambda: self._ask_forget(turn),
            "export": lambda: self._export(turn),
            "profile": lambda: self._profile(turn),
            "why": lambda: self._why(turn),
            "question": lambda: self._question(turn, message, request),
            "correction": lambda: self._correction(turn, message, request),
            "instruction": lambda: self._instruction(turn, message, request),
            "undo": lambda: self._undo(turn, message),
        }[intent]
        handler()

    # --- dialogue pieces --------------------------------------------------------------------
    def _sim(self, message: ChatMessage) -> SimClient:
        return SimClient(self.session, message.robot)

    def _scene(self, turn: Turn, message: ChatMessage) -> Observation:
        """The current observation for a job, with the robot held for this turn; a sim
        that is down is waited for."""
        self._take_robot(turn, message)
        sim = self._sim(message)
        return call_waiting("sim", sim.state, turn.emit, self.cancel, self.wait_for)

    def _profile_now(self, instruction: str, obs: Observation, turn: Turn) -> Profile:
        """The preferences that apply: retrieved for this instruction and scene, plus the
        policies (confirmation, style, name, favourite, constraints) that always apply."""
        try:
            scene = [
                SceneItem(name=o.name, color=o.color, shape=o.shape, category=o.category)
                for o in obs.objects
            ]
            retrieved = self.profiles.retrieve(instruction, scene, RETRIEVE_LIMIT).items
            everything = self.profiles.get().preferences
        except ServiceUnavailable as error:
            turn.emit(
                "status",
                text=f"The profiles service is not answering ({error}); I'll go "
                "without your preferences.",
            )
            turn.say("(I can't reach your preferences right now, so I'm going without them.)")
            return Profile()
        chosen = {r.preference.id: r.preference for r in retrieved}
        for p in everything:
            if p.kind in POLICY_KINDS or p.kind == "placement":
                chosen.setdefault(p.id, p)
        return Profile(list(chosen.values()))

    def _greeting(self) -> str:
        try:
            name = Profile(self.profiles.get().preferences).name()
        except RequestFailed:
            name = ""
        return f'Hello{", " + name if name else ""}! Tell me what to do, or say "help".'

    def _preference_or_unknown(self, turn: Turn, message: ChatMessage, intent: str) -> None:
        """What to remember is the profiles service's extraction; a message read as unknown
        goes there too, so a preference worded in a way the reader missed is not lost."""
        dry = self.profiles.apply(message.text, dry_run=True)
        if not dry.operations:
            turn.summary.intent = "unknown"
            turn.emit("intent", text="unknown")
            lead = {
                "preference": "That sounds like something to remember, but I couldn't tell "
                "what from it.",
                "instruction": "I can see that's an instruction, but not what to do.",
            }.get(intent, "Sorry, I didn't understand that.")
            turn.say(
                f'{lead} I can move things ("put the red block on the blue one"), remember '
                'what you like ("I like red things in the top left corner") and answer '
                'questions ("what do you see?"). Say "help" for more.'
            )
            return
        turn.summary.intent = "preference"
        turn.emit("intent", text="preference")
        applied = self.profiles.apply(
            message.text, message_id=message.message_id, said_at=message.sent_at or time.time()
        )
        turn.summary.preferences_used = [citation(p) for p in applied.changed if p.valid_to is None]
        turn.say(explain.noted(applied.operations))

    def _ask_forget(self, turn: Turn) -> None:
        self.pending = Pending("forget")
        turn.summary.awaiting = "confirmation"
        turn.say(
            "This erases everything I know about you: preferences, examples and history. "
            'Say "yes" to erase, or "no" to keep it.'
        )

    def _forget(self, turn: Turn) -> None:
        counts = self.profiles.forget()
        self.last_episode = None
        total = sum(counts.rows.values())
        turn.say(f"Done: I've forgotten everything about you ({total} stored rows erased).")

    def _export(self, turn: Turn) -> None:
        exported = self.profiles.export()
        data = json.loads(msgspec.json.encode(exported))
        active = sum(1 for p in exported.preferences if p.valid_to is None)
        turn.say(
            f"Here is everything I store about you ({active} active preferences, "
            f"{len(exported.preferences)} with history, {len(exported.examples)} examples):"
            f"\n\n```json\n{json.dumps(data, indent=2)}\n```"
        )

    def _profile(self, turn: Turn) -> None:
        prefs = [p for p in self.profiles.get().preferences if p.valid_to is None]
        turn.summary.preferences_used = [citation(p) for p in prefs]
        turn.say(explain.profile_text(prefs))

    def _why(self, turn: Turn) -> None:
        episode = self.last_episode
        if episode is None:
            turn.say("I haven't done anything for you yet in this conversation.")
            return
        turn.summary.preferences_used = [citation(p) for p in episode.composition.used]
        text = explain.why(episode.composition, episode.record)
        turn.summary.explanation = text
        turn.emit("explanation", text=text)
        turn.say(text)

    def _question(self, turn: Turn, message: ChatMessage, request: Request) -> None:
        obs = self._sim(message).state()  # a question does not wait for a sim that is down
        result = answer_request(request, obs, self.model.answer, self.last_object)
        turn.summary.scene = obs
        if result.clarify:
            turn.say(result.clarify)
            return
        if result.by_model:
            turn.summary.instruction = result.question
            turn.say(f"{result.text[:1].upper()}{result.text[1:]}")
        else:
            turn.say(result.text)

    def _answer_clarification(
        self, turn: Turn, message: ChatMessage, request: Request, pending: Pending
    ) -> bool:
        """True when the message answered the question (False for a new request: one that
        says where to put something, or a job of its own)."""
        says_more = any(
            a.target is not None or a.verb in ("tidy", "sort", "tower") for a in request.actions
        )
        if says_more or request.intent not in ("instruction", "unknown", "question"):
            return False
        obs = self._sim(message).state()
        g = ground(message.text, obs, among=pending.candidates)
        if g.unique is None:
            return False
        self.pending = None
        turn.summary.intent = "clarification"
        turn.emit("intent", text="clarification")
        assert pending.request is not None
        chosen = {**pending.context.chosen, pending.role: g.unique.id}
        context = dataclasses.replace(pending.context, chosen=chosen)
        self._plan_and_run(turn, message, pending.request, obs, context)
        return True

    def _context(self) -> Context:
        return Context(last=self.last_object, placed=self.placed)

    def _instruction(self, turn: Turn, message: ChatMessage, request: Request) -> None:
        obs = self._scene(turn, message)
        self._plan_and_run(turn, message, request, obs, self._context())

    def _correction(self, turn: Turn, message: ChatMessage, request: Request) -> None:
        """A correction that states a standing rule ("no, reds go bottom right") updates the
        profile and redoes the last job under it; one that only says what to do now ("no,
        put it in the bin instead") is done as said, its object the last one moved where it
        names none."""
        dry = self.profiles.apply(message.text, dry_run=True)
        if not dry.operations:
            if request.actions:
                self._instruction(turn, message, request)
            else:
                turn.say(
                    'Sorry, I didn\'t get what to change. Say it like "no, reds go bottom right".'
                )
            return
        ops = [msgspec.structs.replace(op, source="correction") for op in dry.operations]
        applied = self.profiles.apply(
            message.text,
            message_id=message.message_id,
            said_at=message.sent_at or time.time(),
            operations=ops,
        )
        turn.say(explain.noted(applied.operations))
        episode = self.last_episode
        if episode is None or not _redone_by_a_rule(episode):
            return
        turn.say("Redoing the last job the way you want it.")
        obs = self._scene(turn, message)
        self._plan_and_run(turn, message, episode.request, obs, episode.context)

    def _undo(self, turn: Turn, message: ChatMessage) -> None:
        """Put back what the last job moved, judged on the physics like any job."""
        episode = self.last_episode
        if episode is None:
            turn.say("I haven't moved anything for you yet in this conversation.")
            return
        obs = self._scene(turn, message)
        result = undo(episode.record.initial, obs)
        turn.summary.scene = obs
        if isinstance(result, Cannot):
            turn.say(result.reason)
            return
        undoing = Request(text=message.text, intent="undo")
        self._execute(turn, message, undoing, result, None, Context())

    # --- planning and execution -------------------------------------------------------------
    def _plan_and_run(
        self,
        turn: Turn,
        message: ChatMessage,
        request: Request,
        obs: Observation,
        context: Context,
    ) -> None:
        profile = self._profile_now(request.text, obs, turn)
        result = compose(request, obs, profile, self.profiles.infer, context)
        turn.summary.scene = obs
        if isinstance(result, Cannot):
            turn.say(result.reason)
            return
        if isinstance(result, Clarify):
            self.pending = Pending(
                "clarification", request, result.role, result.candidates, context
            )
            turn.summary.awaiting = "clarification"
            turn.say(result.question)
            return
        turn.summary.preferences_used = [citation(p) for p in result.used]
        turn.summary.instruction = "; ".join(t.instruction for t in result.subtasks)
        if profile.confirmation() == "always":
            self.pending = Pending(
                "confirmation", request, composition=result, context=context, profile=profile
            )
            turn.summary.awaiting = "confirmation"
            turn.emit("explanation", text=explain.intent_text(result))
            turn.say(f"{explain.intent_text(result)} Shall I go ahead? (yes / no)")
            return
        self._execute(turn, message, request, result, profile, context)

    def _execute(
        self,
        turn: Turn,
        message: ChatMessage,
        request: Request,
        composition: Composition,
        profile: Profile | None,
        context: Context,
    ) -> None:
        summary = turn.summary
        summary.instruction = "; ".join(t.instruction for t in composition.subtasks)
        summary.preferences_used = [citation(p) for p in composition.used]
        summary.intent = summary.intent or "instruction"
        turn.emit("explanation", text=explain.intent_text(composition))
        self._take_robot(turn, message)
        executor = Executor(self._sim(message), self.model, turn.emit, self.cancel, self.wait_for)
        record = executor.run(composition.subtasks)
        summary.plan = record.plan
        summary.executed = record.executed
        summary.success = record.success
        summary.scene = record.final
        text = explain.outcome(composition, record)
        summary.explanation = text
        turn.emit("explanation", text=text)
        verbosity = (profile or Profile()).verbosity()
        turn.say(explain.reply(composition, record, verbosity))
        self.last_episode = Episode(request, composition, record, text, context)
        if composition.subject is not None:
            self.last_object = composition.subject
        self.placed = composition.placed or self.placed
        if request.actions:
            self.last_verb = request.actions[-1].verb


def _redone_by_a_rule(episode: Episode) -> bool:
    """A job a changed placement rule redoes: one placed by a rule, or a tidy."""
    by_rule = any(p.kind == "placement" for p in episode.composition.used)
    return by_rule or any(a.verb == "tidy" for a in episode.request.actions)


def _part(error: RequestFailed) -> str:
    """ "the simulator (robot sim)" rather than the client's service name "simulator sim"."""
    name = error.service
    if name.startswith(f"{SIM_SERVICE} "):
        return f"the simulator (robot {name.removeprefix(f'{SIM_SERVICE} ')})"
    return f"the {name}"
