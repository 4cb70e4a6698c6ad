"""The ConceptTree client: one object for a running stack's services.

    from concepttree import Client

    with Client.from_stack_dir("var/ctree") as ct:          # what `ctree stack up` saved
        d = ct.predict("frame.png", task="heat-bread")
        print(d.skill)
        print(d.path_text())                                # concept = value vs threshold
        fix = ct.diagnose(d.decision_id, expected_skill="open(microwave)")
        ct.intervene(d.decision_id, fix.edits, operator_id="me")

Every call has a deadline (``deadline_s``, default 30 s; the long streams take ``timeout_s``)
and every failure of a service call raises ``ConceptTreeError`` with the gRPC status code.
"""
from __future__ import annotations

import datetime
import threading
from typing import Any, Callable, Dict, Iterator, List, Mapping, Optional, Sequence, Union

import grpc
from google.protobuf import timestamp_pb2

from concepttree.v1 import (gateway_pb2, gateway_pb2_grpc, policy_pb2, policy_pb2_grpc, store_pb2, store_pb2_grpc,
                            trainer_pb2, trainer_pb2_grpc)

from . import progress as progress_display
from .connection import PathLike, StackAddresses, TlsFiles, make_channel
from .errors import ConceptTreeError, TrainingFailed, from_rpc_error
from .images import ImageInput, frame_from_image
from .records import Decision, Diagnosis, EpisodeEvent, Intervention, TrainingJob, edits_to_proto

TimeInput = Union[datetime.datetime, float, int]

_STUBS: Dict[str, Callable[[grpc.Channel], Any]] = {
    "policy": policy_pb2_grpc.PolicyServiceStub,
    "store": store_pb2_grpc.StoreServiceStub,
    "trainer": trainer_pb2_grpc.TrainerServiceStub,
    "gateway": gateway_pb2_grpc.GatewayServiceStub,
}


def _timestamp(t: TimeInput) -> timestamp_pb2.Timestamp:
    ts = timestamp_pb2.Timestamp()
    if isinstance(t, datetime.datetime):
        ts.FromDatetime(t if t.tzinfo is None else t.astimezone(datetime.timezone.utc).replace(tzinfo=None))
    else:
        ts.FromNanoseconds(int(float(t) * 1e9))
    return ts


class Client:
    """A client of one ConceptTree stack.

    Args:
        addresses: where the services listen (default: the stack's default ports on loopback).
        tls_dir: mutual TLS with the certificates of ``scripts/make_certs.sh DIR`` (``ca.pem``,
            ``<identity>.pem``, ``<identity>.key``); default ``addresses.tls_dir``; "" (or
            none saved) is plaintext, which only a loopback ``--insecure`` stack accepts.
        identity: the certificate to call as ("operator" may act; "viewer" may only read).
        deadline_s: the deadline of every unary call and of an audit query, in seconds.
    """

    def __init__(self, addresses: Optional[StackAddresses] = None, *, tls_dir: Optional[PathLike] = None,
                 identity: str = "operator", deadline_s: float = 30.0) -> None:
        self.addresses = addresses or StackAddresses()
        self.deadline_s = deadline_s
        tls = str(tls_dir) if tls_dir is not None else self.addresses.tls_dir
        self._tls = TlsFiles.load(tls, identity) if tls else None
        self._channels: Dict[str, grpc.Channel] = {}
        self._stubs: Dict[str, Any] = {}
        self._lock = threading.Lock()  # a client may be shared by threads (channels are)

    @classmethod
    def from_stack_dir(cls, data_dir: PathLike, **kwargs: Any) -> "Client":
        """A client of the stack ``ctree stack up --data DIR`` started (``DIR/stack.json``:
        addresses and certificates' directory). Keyword arguments as for ``Client``."""
        return cls(StackAddresses.from_stack_dir(data_dir), **kwargs)

    @classmethod
    def from_base_port(cls, base_port: int, host: str = "127.0.0.1", **kwargs: Any) -> "Client":
        """A client of ``ctree stack up --host HOST --base-port N``."""
        return cls(StackAddresses.from_base_port(base_port, host), **kwargs)

    def close(self) -> None:
        """Closes the channels (a later call opens them again)."""
        with self._lock:
            for ch in self._channels.values():
                ch.close()
            self._channels.clear()
            self._stubs.clear()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _channel(self, service: str) -> grpc.Channel:
        with self._lock:
            if service not in self._channels:
                self._channels[service] = make_channel(self.addresses.of(service), self._tls)
            return self._channels[service]

    def _stub(self, service: str) -> Any:
        channel = self._channel(service)
        with self._lock:
            if service not in self._stubs:
                self._stubs[service] = _STUBS[service](channel)
            return self._stubs[service]

    def _call(self, service: str, method: str, request: Any) -> Any:
        try:
            return getattr(self._stub(service), method)(request, timeout=self.deadline_s)
        except grpc.RpcError as e:
            raise from_rpc_error(f"{service}.{method}", e) from None

    def _stream(self, service: str, method: str, request: Any, timeout_s: float) -> Iterator[Any]:
        call = getattr(self._stub(service), method)(request, timeout=timeout_s)
        try:
            yield from call
        except grpc.RpcError as e:
            raise from_rpc_error(f"{service}.{method}", e) from None
        finally:
            call.cancel()  # a caller that stops reading ends the stream (no-op once it ended)

    def wait_ready(self, services: Sequence[str] = ("policy", "store"), timeout_s: float = 10.0) -> None:
        """Waits until each service's channel connects; ConceptTreeError UNAVAILABLE if not."""
        for s in services:
            try:
                grpc.channel_ready_future(self._channel(s)).result(timeout=timeout_s)
            except grpc.FutureTimeoutError:
                raise ConceptTreeError(f"{s}.connect", grpc.StatusCode.UNAVAILABLE,
                                       f"{self.addresses.of(s)} did not connect within {timeout_s:g} s") from None

    # ---- policy ----

    def predict(self, image: ImageInput, task: str, *, episode_id: str = "", robot_id: str = "", step: int = -1,
                expected_skill: str = "", dry_run: bool = False) -> Decision:
        """The skill the task's active model chooses for ``image``, with its tree path.

        ``image``: a file path, PNG / JPEG bytes, or an RGB uint8 array (height, width, 3).
        The decision is stored (explain / diagnose / intervene / audit find it) unless
        ``dry_run``; with ``episode_id`` the policy keeps c_{t-1} for that episode (history
        models), and ``step`` / ``robot_id`` / ``expected_skill`` are recorded with it.
        """
        req = policy_pb2.PredictRequest(task=task, frame=frame_from_image(image, robot_id), episode_id=episode_id,
                                        robot_id=robot_id, step=step, expected_skill=expected_skill,
                                        dry_run=dry_run)
        return Decision.from_proto(self._call("policy", "Predict", req).decision)

    def explain(self, decision_id: str) -> Decision:
        """A stored decision with its path."""
        resp = self._call("policy", "Explain", policy_pb2.ExplainRequest(decision_id=decision_id))
        return Decision.from_proto(resp.decision)

    def diagnose(self, decision_id: str, expected_skill: str = "") -> Diagnosis:
        """Where a wrong decision's path leaves the nearest path to ``expected_skill`` (default:
        the expected skill recorded with the decision) and the concept edits that reach it."""
        req = policy_pb2.DiagnoseRequest(decision_id=decision_id, expected_skill=expected_skill)
        return Diagnosis.from_proto(self._call("policy", "Diagnose", req))

    def intervene(self, decision_id: str, edits: Mapping[str, float], operator_id: str = "") -> Intervention:
        """Sets concepts of a stored decision (``{"door_open": 1.0}``; ``prev_<concept>`` for
        the history copy) and returns the recomputed path; stored as an intervention."""
        req = policy_pb2.InterveneRequest(decision_id=decision_id, edits=edits_to_proto(edits),
                                          operator_id=operator_id)
        return Intervention.from_proto(self._call("policy", "Intervene", req).intervention)

    # ---- store ----

    def skills(self, task: str) -> List[str]:
        """The names of the task's skills (its skill library in the store)."""
        resp = self._call("store", "GetSkillLibrary", store_pb2.GetSkillLibraryRequest(task=task))
        return [s.name for s in resp.library.skills]

    def audit(self, *, episode_id: str = "", robot_id: str = "", model_version: str = "", predicted_skill: str = "",
              expected_skill: str = "", mismatch_only: bool = False, concept_on_path: str = "",
              intervened: Optional[bool] = None, since: Optional[TimeInput] = None,
              until: Optional[TimeInput] = None, limit: int = 100) -> List[Decision]:
        """Stored decisions, oldest first, filtered (unset filters keep everything).

        ``intervened``: True / False keeps only decisions with / without an operator's
        intervention; ``since`` / ``until``: datetimes (naive = UTC) or Unix seconds;
        ``limit``: at most this many (0: no limit).
        """
        req = store_pb2.AuditRequest(episode_id=episode_id, robot_id=robot_id, model_version=model_version,
                                     predicted_skill=predicted_skill, expected_skill=expected_skill,
                                     mismatch_only=mismatch_only, concept_on_path=concept_on_path, limit=limit)
        if intervened is not None:
            req.intervened = (store_pb2.INTERVENTION_FILTER_INTERVENED if intervened
                              else store_pb2.INTERVENTION_FILTER_NOT_INTERVENED)
        if since is not None:
            req.since.CopyFrom(_timestamp(since))
        if until is not None:
            req.until.CopyFrom(_timestamp(until))
        return [Decision.from_proto(d) for page in self._stream("store", "Audit", req, self.deadline_s)
                for d in page.decisions]

    # ---- gateway ----

    def watch_episode(self, episode_id: Optional[str] = None, *, after_sequence: int = 0,
                      timeout_s: float = 3600.0) -> Iterator[EpisodeEvent]:
        """The gateway's events of one episode, or of every episode when ``episode_id`` is None.

        A named episode's past events come first and the iterator ends after its "ended"
        event (NOT_FOUND if the gateway does not know it); watching every episode starts now
        and goes on until ``timeout_s`` or until the caller stops iterating (which ends the
        stream). ``after_sequence`` resumes after that event number.
        """
        req = gateway_pb2.WatchEpisodeRequest(episode_id=episode_id or "", after_sequence=after_sequence)
        for resp in self._stream("gateway", "WatchEpisode", req, timeout_s):
            yield EpisodeEvent.from_proto(resp.event)

    # ---- trainer ----

    def start_training(self, task: str, *, steps: int = 1000, history: bool = True, seed: int = 0,
                       activate: bool = False, episode_ids: Sequence[str] = (),
                       skill_loss_weight: Optional[float] = None, max_depth: Optional[int] = None,
                       annotator: str = "sim-vlm", validation_fraction: float = 0.2) -> TrainingJob:
        """Starts a training job on the classic encoder and returns it queued (its id set).

        ``episode_ids``: the episodes to train on (default every "train" episode of the task);
        unset ``skill_loss_weight`` / ``max_depth``: the task's training defaults;
        ``activate``: make the model the task's active one when the job succeeds.
        """
        req = trainer_pb2.StartTrainingRequest(task=task, steps=steps, history=history, seed=seed, activate=activate,
                                               episode_ids=list(episode_ids), annotator=annotator,
                                               validation_fraction=validation_fraction)
        if skill_loss_weight is not None:
            req.skill_loss_weight = skill_loss_weight
        if max_depth is not None:
            req.max_depth = max_depth
        return TrainingJob.from_proto(self._call("trainer", "StartTraining", req).job)

    def get_job(self, job_id: str) -> TrainingJob:
        """A training job's state now."""
        return TrainingJob.from_proto(self._call("trainer", "GetJob", trainer_pb2.GetJobRequest(job_id=job_id)).job)

    def follow_job(self, job_id: str, *, progress: progress_display.Progress = True,
                   timeout_s: float = 3600.0) -> TrainingJob:
        """Follows a job until it ends and returns its final state.

        ``progress``: True shows a progress bar on stderr (tqdm's when installed), False
        nothing, a callable receives every TrainingJob update. Raises TrainingFailed when the
        job fails or is canceled.
        """
        show = progress_display.resolve(progress)
        last: Optional[TrainingJob] = None
        req = trainer_pb2.WatchJobRequest(job_id=job_id)
        for resp in self._stream("trainer", "WatchJob", req, timeout_s):
            last = TrainingJob.from_proto(resp.job)
            if show is not None:
                show(last)
        if last is None or not last.done:
            last = self.get_job(job_id)
        if last.state != "succeeded":
            raise TrainingFailed(last)
        return last

    def train(self, task: str, *, progress: progress_display.Progress = True, timeout_s: float = 3600.0,
              **options: Any) -> TrainingJob:
        """Starts a training job (options as for ``start_training``: steps, activate, ...) and
        follows it to the end with a progress bar; returns the succeeded job (its
        ``model_version`` and validation ``metrics``)."""
        job = self.start_training(task, **options)
        return self.follow_job(job.job_id, progress=progress, timeout_s=timeout_s)
