"""The service's settings, from the environment.

``GAITTUNE_STORAGE`` (the Optuna storage URL), ``GAITTUNE_ARTIFACTS`` (the artifact
folder of the studies it creates; every worker must see it), ``GAITTUNE_API_KEYS``
(comma-separated keys, each 16 characters or more), and limits:
``GAITTUNE_MAX_TRIALS``, ``GAITTUNE_MAX_MESH``, ``GAITTUNE_MAX_BODY_BYTES``,
``GAITTUNE_READ_CACHE_S``. The client
never names a storage or a folder: both are the operator's.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from tuner.definition import MESH_LIMITS, field_errors
from tuner.storage import DEFAULT_STORAGE, default_artifact_dir

#: The shortest key accepted: a guessable key would make the server as good as open.
MIN_KEY_LENGTH = 16
ENVIRONMENT = {
    "storage": "GAITTUNE_STORAGE",
    "artifacts": "GAITTUNE_ARTIFACTS",
    "api_keys": "GAITTUNE_API_KEYS",
    "max_trials": "GAITTUNE_MAX_TRIALS",
    "max_mesh": "GAITTUNE_MAX_MESH",
    "max_body_bytes": "GAITTUNE_MAX_BODY_BYTES",
    "read_cache_s": "GAITTUNE_READ_CACHE_S",
}


class Settings(BaseModel):
    """What the operator sets.

    Attributes
    ----------
    storage : Optuna storage URL.
    artifacts : artifact folder of the studies and jobs the service creates (default
        beside the storage file, see :func:`tuner.storage.default_artifact_dir`).
    api_keys : the keys mutating requests must carry in ``X-API-Key``; none means a key
        generated at start and printed once (:func:`api.app.create_app`).
    max_trials, max_mesh : the largest trial budget and mesh a submitted study or job
        may ask for (larger is a 422 naming the field); the mesh in trapezoidal
        intervals, its max_mesh + 1 collocation points the cap of every scheme.
    max_body_bytes : the largest request body (larger is a 413).
    read_cache_s : how old a study's state a read may return [s] (:class:`api.views.Snapshots`;
        0 reads the storage at every request).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    storage: str = DEFAULT_STORAGE
    artifacts: Path | None = None
    api_keys: tuple[str, ...] = ()
    max_trials: int = Field(default=1000, ge=1)
    max_mesh: int = Field(default=100, ge=MESH_LIMITS[0], le=MESH_LIMITS[1])
    max_body_bytes: int = Field(default=64 * 1024, ge=1024)
    read_cache_s: float = Field(default=1.0, ge=0, le=60)

    @field_validator("api_keys")
    @classmethod
    def _long_keys(cls, keys: tuple[str, ...]) -> tuple[str, ...]:
        if any(len(k) < MIN_KEY_LENGTH for k in keys):
            raise ValueError(f"each key needs {MIN_KEY_LENGTH} characters or more")
        return keys

    @property
    def artifact_dir(self) -> Path:
        """The artifact folder of new studies."""
        return self.artifacts if self.artifacts is not None else default_artifact_dir(self.storage)

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None, **overrides: object) -> Settings:
        """The settings of the environment (``os.environ`` by default), then
        ``overrides`` (those not ``None``).

        Raises
        ------
        ValueError
            A bad value, naming its environment variable.
        """
        environ = os.environ if environ is None else environ
        values: dict[str, object] = {}
        for field, variable in ENVIRONMENT.items():
            raw = environ.get(variable, "").strip()
            if raw:
                values[field] = (
                    tuple(k.strip() for k in raw.split(",") if k.strip())
                    if field == "api_keys"
                    else raw
                )
        values |= {k: v for k, v in overrides.items() if v is not None}
        try:
            return cls.model_validate(values)
        except ValidationError as exc:
            where, message = field_errors(exc.errors())[0]
            raise ValueError(f"{ENVIRONMENT.get(where, where)}: {message}") from None
