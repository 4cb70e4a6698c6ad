"""concepttree: a Python client of the ConceptTree services (an explainable robot policy).

    from concepttree import Client
    ct = Client.from_stack_dir("var/ctree")               # the stack `ctree stack up` started
    decision = ct.predict("frame.png", task="heat-bread")
    print(decision.skill, decision.path_text(), sep="\n")

The gRPC stubs (``concepttree.v1``) are generated from proto/ at build time into the build
tree (build/clients/python); see clients/python/README.md.
"""
try:
    from .v1 import common_pb2 as _stubs
    del _stubs
except ImportError as e:  # the source folder alone: the stubs live in the build tree
    raise ImportError("concepttree's gRPC stubs (concepttree.v1) are missing: build them with "
                      "`ninja -C build concepttree_python` and import from PYTHONPATH=build/clients/python "
                      f"({e})") from None

from .client import Client
from .connection import StackAddresses
from .errors import ConceptTreeError, TrainingFailed
from .records import Decision, Diagnosis, EpisodeEvent, Intervention, PathStep, TrainingJob

__version__ = "0.1.0"

__all__ = [
    "Client", "StackAddresses", "ConceptTreeError", "TrainingFailed", "Decision", "Diagnosis", "EpisodeEvent",
    "Intervention", "PathStep", "TrainingJob",
]
