"""The user-facing entry point: ``prepare(object) -> ObjectModel``, with caching."""

from __future__ import annotations

import dataclasses
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import cast

from ..errors import ModelWarning, SettingsError
from ..objects.catalogue import resolve_object
from .cache import ModelCache, cache_key
from .grasps import GraspSettings
from .gripper import Gripper
from .mesh import MeshSettings, load_mesh
from .pipeline import ModelSettings, ObjectModel, Progress, build_model
from .sanity import gripper_size_warning, require_usable_grasps

__all__ = ["PrepareReport", "prepare", "prepare_with_report"]


@dataclass(frozen=True)
class PrepareReport:
    """How :func:`prepare_with_report` obtained its model.

    Attributes
    ----------
    model : ObjectModel
    cached : bool
        True when the model was loaded from the cache.
    cache_path : Path or None
        The cache entry (None when caching is off).
    cache_problem : str or None
        Why an existing entry was not used (it was rebuilt).
    """

    model: ObjectModel
    cached: bool
    cache_path: Path | None
    cache_problem: str | None = None

    def __repr__(self) -> str:
        how = "from the cache" if self.cached else "built"
        return f"PrepareReport({how}, {self.model!r})"


def make_settings(
    *,
    units: str | None = None,
    default_units: str | None = None,
    normalize: bool = False,
    hausdorff: float | None = None,
    hausdorff_fraction: float | None = None,
    seed: int = 0,
    com: tuple[float, float, float] | None = None,
    gripper: Gripper | None = None,
    grasps: GraspSettings | None = None,
    face_budget: int | None = None,
) -> ModelSettings:
    """Settings from the options that ``prepare`` and the CLI share."""
    if seed is None or int(seed) != seed or seed < 0:
        raise SettingsError(f"seed must be a non-negative integer, got {seed!r}")
    limits = {} if face_budget is None else {"face_budget": face_budget}
    mesh = MeshSettings(
        units=units or default_units or "m",
        normalize=normalize,
        # MeshSettings checks that there are 3 (the CLI and callers may pass any length).
        com_obj=cast("tuple[float, float, float]", tuple(float(c) for c in com)) if com is not None else None,
        **limits,
    )
    return ModelSettings(
        mesh=mesh,
        hausdorff=hausdorff,
        hausdorff_fraction=0.01 if hausdorff_fraction is None else hausdorff_fraction,
        grasps=grasps or GraspSettings(),
        gripper=gripper,
        seed=int(seed),
    )


def prepare_with_report(
    obj: str | os.PathLike,
    *,
    units: str | None = None,
    normalize: bool = False,
    hausdorff: float | None = None,
    hausdorff_fraction: float | None = None,
    seed: int = 0,
    com: tuple[float, float, float] | None = None,
    gripper: Gripper | None = None,
    grasps: GraspSettings | None = None,
    cache: str | os.PathLike | bool | None = None,
    progress: Progress | None = None,
    face_budget: int | None = None,
) -> PrepareReport:
    """Like :func:`prepare`, and say whether the cache was used."""
    source = resolve_object(obj)
    settings = make_settings(
        units=units,
        default_units=source.default_units,
        normalize=normalize,
        hausdorff=hausdorff,
        hausdorff_fraction=hausdorff_fraction,
        seed=seed,
        com=com,
        gripper=gripper,
        grasps=grasps,
        face_budget=face_budget,
    )
    key = cache_key(source.sha256, settings)
    # `cache in (None, True)` compares with ==, which mypy does not narrow on.
    store = (
        None
        if cache is False
        else ModelCache(None if cache in (None, True) else cast("str | os.PathLike", cache))
    )
    problem = None
    if store is not None:
        hit = store.load(source.spec, key)
        if hit.model is not None:
            _warn_size(source.spec, hit.model.mesh, settings)  # said on every load, not only the first
            require_usable_grasps(hit.model)  # an entry written before this refusal existed
            # The entry is keyed by the mesh's bytes: the same file may have moved or be
            # named another way since, and plans must name the file as it is now.
            model = hit.model
            if (model.name, model.mesh_path) != (source.spec, str(source.path)):
                model = dataclasses.replace(model, name=source.spec, mesh_path=str(source.path))
            return PrepareReport(model, True, hit.path)
        problem = hit.problem
        if problem:
            warnings.warn(
                f"cache entry {hit.path} is invalid ({problem}); rebuilding it",
                ModelWarning,
                stacklevel=2,
            )
    mesh = load_mesh(source.path, settings.mesh, progress=progress)
    notes = [r for r in mesh.repairs if not r.startswith("merged")]  # STL's split vertices: routine
    if notes:
        warnings.warn(f"{source.spec}: {'; '.join(notes)}", ModelWarning, stacklevel=2)
    _warn_size(source.spec, mesh, settings)  # before the pipeline, which may then refuse the model
    # A refused model (ModelError) raises here, before the cache is written: no entry is left.
    model = build_model(
        mesh,
        settings,
        name=source.spec,
        mesh_path=str(source.path),
        mesh_sha256=source.sha256,
        progress=progress,
    )
    path = store.store(model, key) if store is not None else None
    return PrepareReport(model, False, path, problem)


def _warn_size(spec: str, mesh, settings: ModelSettings) -> None:
    message = gripper_size_warning(mesh, settings)
    if message:
        warnings.warn(f"{spec}: {message}", ModelWarning, stacklevel=3)


def prepare(
    obj: str | os.PathLike,
    *,
    units: str | None = None,
    normalize: bool = False,
    hausdorff: float | None = None,
    hausdorff_fraction: float | None = None,
    seed: int = 0,
    com: tuple[float, float, float] | None = None,
    gripper: Gripper | None = None,
    grasps: GraspSettings | None = None,
    cache: str | os.PathLike | bool | None = None,
    progress: Progress | None = None,
    face_budget: int | None = None,
) -> ObjectModel:
    """Build (or load from the cache) the object model of a mesh.

    Parameters
    ----------
    obj : str or path
        A mesh file, or a built-in name such as ``ycb:035_power_drill`` or ``dexnet:mug``.
    units : {"m", "cm", "mm"}, optional
        Units of the file; default the collection's (YCB: m, Dex-Net: mm) or metres.
    normalize : bool
        Scale the object to fit a 1 m cube (the paper's study).
    hausdorff : float, optional
        Hausdorff bound of the simplified hull, metres.
    hausdorff_fraction : float, optional
        The bound as a fraction of the bounding-box diagonal when ``hausdorff`` is
        not given (default 0.01).
    seed : int
        Seed of the grasp sampler.
    com : (3,) float, optional
        Centre of mass in the object frame, overriding the uniform-density centroid.
    gripper : Gripper, optional
    grasps : GraspSettings, optional
    cache : path or bool, optional
        Cache folder; None for the default, False to neither read nor write.
    progress : callable, optional
        ``progress(stage, done, total)``.
    face_budget : int, optional
        A mesh of more faces (a scan) is reduced to at most this many for grasps and
        collisions, with a measured error bound that collision checks keep as a margin;
        its convex hull, volume and centre of mass stay the file's (default 200,000:
        :class:`~pivotplan.model.mesh.MeshSettings`).

    Returns
    -------
    ObjectModel
    """
    return prepare_with_report(
        obj,
        units=units,
        normalize=normalize,
        hausdorff=hausdorff,
        hausdorff_fraction=hausdorff_fraction,
        seed=seed,
        com=com,
        gripper=gripper,
        grasps=grasps,
        cache=cache,
        progress=progress,
        face_budget=face_budget,
    ).model
