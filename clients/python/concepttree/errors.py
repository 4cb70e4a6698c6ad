"""The one exception the client raises for a failed service call."""
from __future__ import annotations

from typing import TYPE_CHECKING, Optional

import grpc

if TYPE_CHECKING:
    from .records import TrainingJob


class ConceptTreeError(Exception):
    """A call to a ConceptTree service failed.

    Attributes:
        code: the gRPC status code (``grpc.StatusCode.NOT_FOUND`` ...).
        details: the service's message, e.g. ``"decision 'x' not found"``.
        rpc: which call failed, as ``"service.Method"`` (``"policy.Predict"``).

    ``str(error)`` names all three: ``policy.Predict: NOT_FOUND: task 'x' has no active model``.
    """

    def __init__(self, rpc: str, code: grpc.StatusCode, details: str) -> None:
        self.rpc = rpc
        self.code = code
        self.details = details
        super().__init__(f"{rpc}: {code.name}: {details}")

    @property
    def code_name(self) -> str:
        """The status code's name, e.g. ``"INVALID_ARGUMENT"``."""
        return self.code.name


class TrainingFailed(ConceptTreeError):
    """A training job ended without a model (failed or canceled); ``job`` is its last state."""

    def __init__(self, job: "TrainingJob") -> None:
        self.job = job
        super().__init__("trainer.WatchJob", grpc.StatusCode.ABORTED,
                         f"job {job.job_id} {job.state}" + (f": {job.error}" if job.error else ""))


def from_rpc_error(rpc: str, error: grpc.RpcError) -> ConceptTreeError:
    """The ConceptTreeError for a ``grpc.RpcError`` raised by call ``rpc``."""
    code: Optional[grpc.StatusCode] = error.code() if hasattr(error, "code") else None
    details: Optional[str] = error.details() if hasattr(error, "details") else None
    return ConceptTreeError(rpc, code or grpc.StatusCode.UNKNOWN, details or str(error))
