"""The Map Manager workspace: a folder with ``mapmanager.db`` and one SLAM database per map.

``mapmanager.db`` (SQLite, WAL) holds the maps (configuration, origin), link points (their pose in
both maps, global pose and covariance), candidates, their front and rear images (PNG/JPEG blobs)
and point clouds (zlib-compressed float32 blobs), the edges between link points of a map, the
events, the graph optimisations, the robot's global poses and each run's effective configuration.
``map_<id>.db`` files belong to the per-map SLAM (``mapmgr/slam``); this package only names them.

One module per job: ``schema`` (the SQL, version probe, lock, connecting), ``codecs`` (image and
cloud blobs, poses and payloads as columns), ``rows`` (the typed rows reads return), ``reads``
(every query), ``tx`` (the writes of one event), ``workspace`` (lifecycle, transactions, reads,
deletions). Outside this package nobody writes SQL on a workspace.
"""
from mapmgr.store.codecs import CLOUD_CODEC, decode_cloud, decode_image, encode_cloud, encode_image
from mapmgr.store.errors import ConfirmationRequired, OverwriteError, SchemaError, StoreError, WorkspaceLockedError
from mapmgr.store.rows import (CandidateRow, CheckpointRow, EdgeRow, EventRow, GlobalPoseRow, ImageRow, LinkPointRow,
                               MapRow, OptimisationRow, RunRow, SessionRow)
from mapmgr.store.schema import DB_NAME, LOCK_NAME, OWNER_KINDS, SCHEMA_VERSION, slam_db_path
from mapmgr.store.tx import Tx
from mapmgr.store.workspace import Workspace

__all__ = [
    "CLOUD_CODEC", "DB_NAME", "LOCK_NAME", "OWNER_KINDS", "SCHEMA_VERSION",
    "CandidateRow", "CheckpointRow", "ConfirmationRequired", "EdgeRow", "EventRow", "GlobalPoseRow", "ImageRow",
    "LinkPointRow", "MapRow", "OptimisationRow", "OverwriteError", "RunRow", "SchemaError", "SessionRow", "StoreError",
    "Tx", "Workspace",
    "WorkspaceLockedError", "decode_cloud", "decode_image", "encode_cloud", "encode_image", "slam_db_path",
]
