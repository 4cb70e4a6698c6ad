"""Typed records the client returns, made from the services' protobuf messages.

Every record is a frozen dataclass with plain Python fields; ``from_proto`` builds it from the
message of ``concepttree.v1`` (the generated stubs). Enum values are lower-case labels without
their prefix, as ``ctree`` prints them: ``"decision"``, ``"concept_layer"``, ``"succeeded"``.
"""
from __future__ import annotations

import datetime
from dataclasses import dataclass, field
from typing import Any, Dict, Mapping, Optional, Tuple

from concepttree.v1 import common_pb2, gateway_pb2, policy_pb2, records_pb2, trainer_pb2

#: The prefix of a history-copy concept (c_{t-1}) in edits and printed paths, as in ``ctree``.
HISTORY_PREFIX = "prev_"


def enum_label(enum: Any, value: int, prefix: str) -> str:
    """``enum``'s name for ``value`` without ``prefix``, in lower case; "unknown" if unnamed."""
    try:
        name = enum.Name(value)
    except ValueError:
        return "unknown"
    return (name[len(prefix):] if name.startswith(prefix) else name).lower()


def _time(ts: Any) -> Optional[datetime.datetime]:
    if ts.seconds == 0 and ts.nanos == 0:
        return None
    return ts.ToDatetime(tzinfo=datetime.timezone.utc)


def concept_key(name: str, history: bool) -> str:
    """A concept's key in edits and paths: ``name``, or ``prev_name`` for the history copy."""
    return HISTORY_PREFIX + name if history else name


@dataclass(frozen=True)
class PathStep:
    """One internal tree node on a decision path: ``concept = value`` against ``threshold``.

    The tree goes left (the predicate is false) when ``value <= threshold`` and right (true)
    otherwise. ``history`` is True when the node tests c_{t-1}, the previous step's copy.
    """

    node: int
    concept: str
    history: bool
    value: float
    threshold: float
    went_right: bool

    @property
    def went_left(self) -> bool:
        """Whether the decision took the left (``value <= threshold``, false) branch."""
        return not self.went_right

    @property
    def key(self) -> str:
        """The concept as edits name it: ``prev_<concept>`` for the history copy."""
        return concept_key(self.concept, self.history)

    def __str__(self) -> str:
        op, branch = ("> ", "true") if self.went_right else ("<=", "false")
        return (f"node {self.node:3d}  {self.key:<34} = {self.value:.4f} {op} {self.threshold:.4f}"
                f" -> {branch}")

    @classmethod
    def from_proto(cls, s: common_pb2.PathStep) -> "PathStep":
        return cls(node=s.node, concept=s.concept_name, history=s.copy == common_pb2.CONCEPT_COPY_HISTORY,
                   value=s.value, threshold=s.threshold, went_right=s.branch == common_pb2.BRANCH_RIGHT)


def _path(p: common_pb2.DecisionPath) -> Tuple[PathStep, ...]:
    return tuple(PathStep.from_proto(s) for s in p.steps)


def path_text(path: Tuple[PathStep, ...], leaf: int) -> str:
    """A path as lines, root first, then the leaf (the format ``ctree explain`` prints)."""
    return "".join(f"  {s}\n" for s in path) + f"  leaf {leaf:3d}\n"


def _concepts(v: common_pb2.ConceptVector) -> Dict[str, float]:
    return dict(zip(v.names, v.values))


@dataclass(frozen=True)
class Decision:
    """One policy decision: the skill, the tree path that chose it, and what it was made on."""

    decision_id: str
    skill: str
    model_version: str
    path: Tuple[PathStep, ...]
    leaf: int
    concepts: Dict[str, float] = field(default_factory=dict)
    previous_concepts: Dict[str, float] = field(default_factory=dict)
    leaf_distribution: Dict[str, float] = field(default_factory=dict)
    min_margin: float = 0.0
    path_confidence: float = 0.0
    episode_id: str = ""
    robot_id: str = ""
    step: int = -1
    frame_id: int = 0
    expected_skill: str = ""
    intervened: bool = False
    time: Optional[datetime.datetime] = None

    @property
    def mismatch(self) -> bool:
        """Whether an expected skill is known and differs from the prediction."""
        return bool(self.expected_skill) and self.expected_skill != self.skill

    def path_text(self) -> str:
        """The path as lines ``node N  concept = value <= threshold -> false``, then the leaf."""
        return path_text(self.path, self.leaf)

    @classmethod
    def from_proto(cls, d: common_pb2.Decision) -> "Decision":
        return cls(decision_id=d.decision_id, skill=d.skill, model_version=d.model_version, path=_path(d.path),
                   leaf=d.path.leaf, concepts=_concepts(d.concepts), previous_concepts=_concepts(d.previous_concepts),
                   leaf_distribution={p.skill: p.probability for p in d.leaf_distribution},
                   min_margin=d.min_margin, path_confidence=d.path_confidence, episode_id=d.episode_id,
                   robot_id=d.robot_id, step=d.step, frame_id=d.frame_id, expected_skill=d.expected_skill,
                   intervened=d.intervened, time=_time(d.time))


def _edits(edits: Any) -> Dict[str, float]:
    return {concept_key(e.concept_name, e.copy == common_pb2.CONCEPT_COPY_HISTORY): e.value for e in edits}


def edits_to_proto(edits: Mapping[str, float]) -> list:
    """``{"door_open": 1.0, "prev_door_open": 0.0}`` as ConceptEdit messages."""
    out = []
    for key, value in edits.items():
        history = key.startswith(HISTORY_PREFIX)
        out.append(common_pb2.ConceptEdit(
            concept_name=key[len(HISTORY_PREFIX):] if history else key, value=float(value),
            copy=common_pb2.CONCEPT_COPY_HISTORY if history else common_pb2.CONCEPT_COPY_CURRENT))
    return out


@dataclass(frozen=True)
class Intervention:
    """An operator's concept edits on a stored decision and the path they lead to (stored)."""

    intervention_id: str
    decision_id: str
    edits: Dict[str, float]
    new_skill: str
    path: Tuple[PathStep, ...]
    leaf: int
    operator_id: str = ""
    time: Optional[datetime.datetime] = None

    def path_text(self) -> str:
        """The new path as lines, root first, then the leaf."""
        return path_text(self.path, self.leaf)

    @classmethod
    def from_proto(cls, iv: common_pb2.Intervention) -> "Intervention":
        return cls(intervention_id=iv.intervention_id, decision_id=iv.decision_id, edits=_edits(iv.edits),
                   new_skill=iv.new_skill, path=_path(iv.new_path), leaf=iv.new_path.leaf,
                   operator_id=iv.operator_id, time=_time(iv.time))


@dataclass(frozen=True)
class Diagnosis:
    """Why a decision is wrong: the node where its path leaves the nearest correct one.

    ``edits`` (``{concept_key: value}``) reach that correct path; pass them to
    ``Client.intervene`` to store the correction. ``lower_bound < value <= upper_bound`` is the
    interval the correct path allows the divergent concept (None: unbounded).
    """

    decision_id: str
    predicted_skill: str
    expected_skill: str
    divergent_node: int
    concept: str
    history: bool
    value: float
    threshold: float
    went_right: bool
    needs_right: bool
    suggested_value: float
    edits: Dict[str, float]
    single_edit: bool
    skill_after_edit: str
    shared_prefix: int = 0
    target_leaf: int = 0
    lower_bound: Optional[float] = None
    upper_bound: Optional[float] = None

    @classmethod
    def from_proto(cls, d: policy_pb2.DiagnoseResponse) -> "Diagnosis":
        return cls(decision_id=d.decision_id, predicted_skill=d.predicted_skill, expected_skill=d.expected_skill,
                   divergent_node=d.divergent_node, concept=d.concept_name,
                   history=d.copy == common_pb2.CONCEPT_COPY_HISTORY, value=d.value, threshold=d.threshold,
                   went_right=d.taken == common_pb2.BRANCH_RIGHT, needs_right=d.required == common_pb2.BRANCH_RIGHT,
                   suggested_value=d.suggested_value, edits=_edits(d.edits), single_edit=d.single_edit,
                   skill_after_edit=d.skill_after_edit, shared_prefix=d.shared_prefix, target_leaf=d.target_leaf,
                   lower_bound=d.lower_bound if d.HasField("lower_bound") else None,
                   upper_bound=d.upper_bound if d.HasField("upper_bound") else None)


@dataclass(frozen=True)
class EpisodeEvent:
    """One event of an episode on the gateway; ``kind`` is e.g. "started", "decision", "ended"."""

    episode_id: str
    kind: str
    sequence: int
    step: int = 0
    skill: str = ""
    detail: str = ""
    robot_id: str = ""
    decision_id: str = ""
    command_id: str = ""
    command_state: str = ""
    progress: float = 0.0
    time: Optional[datetime.datetime] = None

    @classmethod
    def from_proto(cls, e: gateway_pb2.EpisodeEvent) -> "EpisodeEvent":
        return cls(episode_id=e.episode_id, kind=enum_label(gateway_pb2.EpisodeEventKind, e.kind, "EPISODE_EVENT_"),
                   sequence=e.event_sequence, step=e.step, skill=e.skill, detail=e.detail, robot_id=e.robot_id,
                   decision_id=e.decision_id, command_id=e.command_id,
                   command_state=enum_label(records_pb2.CommandState, e.command_state, "COMMAND_STATE_")
                   if e.command_state else "",
                   progress=e.progress, time=_time(e.time))


@dataclass(frozen=True)
class TrainingJob:
    """A training job's state: ``state`` "queued" / "running" / "succeeded" / "failed" /
    "canceled", ``stage`` "loading" ... "finished", ``step`` of ``total_steps`` in the stage."""

    job_id: str
    state: str
    stage: str
    step: int = 0
    total_steps: int = 0
    loss: float = 0.0
    eta_s: float = 0.0
    model_version: str = ""
    error: str = ""
    metrics: Dict[str, float] = field(default_factory=dict)

    @property
    def done(self) -> bool:
        """Whether the job has ended (succeeded, failed or canceled)."""
        return self.state in ("succeeded", "failed", "canceled")

    @property
    def fraction(self) -> float:
        """Progress within the current stage, 0..1."""
        return self.step / self.total_steps if self.total_steps > 0 else 0.0

    @classmethod
    def from_proto(cls, j: trainer_pb2.TrainingJob) -> "TrainingJob":
        return cls(job_id=j.job_id, state=enum_label(trainer_pb2.JobState, j.state, "JOB_STATE_"),
                   stage=enum_label(trainer_pb2.TrainingStage, j.stage, "TRAINING_STAGE_"), step=j.step,
                   total_steps=j.total_steps, loss=j.loss, eta_s=j.eta_s, model_version=j.model_version,
                   error=j.error, metrics=dict(j.metrics))
