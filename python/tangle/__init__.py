"""tangle from Python: generate scenes of entangled tubes, perceive them, score the perception.

The C++ library does the work (``tangle._core``); this module gives it a Python face:

* :func:`generate`, :func:`render`, :func:`load_scene` and :func:`scenes` give :class:`Scene`
  objects whose arrays (``cloud``, ``depth``, ``depth_exact``, ``labels``) are numpy views on
  the C++ buffers, without copies;
* :func:`perceive` runs a built-in pipeline on a scene, a :class:`Cloud` or a numpy array;
* :func:`evaluate` scores tubes (a :class:`Tubes`, a ``tubes.json`` dict or path) against a
  scene's ground truth;
* truth, spec, tubes and metrics are :class:`Record` objects: the JSON files of the CLI parsed
  into dicts whose keys can also be read as attributes (``metrics.micro_recall``).

Bad input raises ``ValueError`` with the message the CLI prints. Long calls release the GIL.
"""
import json as _json
import os as _os

from . import _core
from ._core import Cloud, Scene, Tubes

__version__ = _core.__version__

__all__ = [
    "Cloud", "Record", "Scene", "Tubes", "evaluate", "generate", "load_scene", "perceive",
    "read_cloud", "render", "scenes", "tubes",
]


class Record(dict):
    """A JSON object as a dict whose keys are also attributes (``r.key`` is ``r["key"]``)."""

    __slots__ = ()

    def __getattr__(self, name):
        try:
            return self[name]
        except KeyError:
            raise AttributeError(name) from None


def _loads(text):
    return _json.loads(text, object_hook=Record)


def _truth(self):
    """Ground truth of the scene (the content of truth.json) as a :class:`Record`."""
    cached = self.__dict__.get("_truth")
    if cached is None:
        cached = self.__dict__["_truth"] = _loads(self._truth_json())
    return cached


def _spec(self):
    """The resolved scene spec (the content of spec.json) as a :class:`Record`."""
    return _loads(self._spec_json())


def _scene_repr(self):
    return "<tangle.Scene %s: %d tubes, %d x %d>" % (
        self.truth.scene_name, len(self.truth.tubes), self.width, self.height)


Scene.truth = property(_truth)
Scene.spec = property(_spec)
Scene.times = property(lambda self: Record(self._times()),
                       doc="Seconds per stage: generate_s, settle_s, render_s, write_s.")
Scene.__repr__ = _scene_repr


def _tubes_data(self):
    """The content of tubes.json as a :class:`Record` (parsed once)."""
    cached = self.__dict__.get("_data")
    if cached is None:
        cached = self.__dict__["_data"] = _loads(self._json())
    return cached


Tubes.data = property(_tubes_data)
Tubes.summary = property(lambda self: self.data.summary,
                         doc="Timing per phase and counts (tubes.json 'summary').")
Tubes.__repr__ = lambda self: "<tangle.Tubes: %d tubes, pipeline %s>" % (
    len(self), self.data.pipeline)


def generate(spec="paper_bin_10", seed=None, sensor=None):
    """Generate one scene in memory: tubes, Bullet settling, sensor frame, ground truth.

    ``spec`` is a built-in spec name (``"paper_bin_10"``), a path to a spec file, or a dict
    with a spec's fields. ``seed`` and ``sensor`` (a preset name or file) override the spec's,
    like ``tangle generate --seed --sensor``. The same spec and seed give the same arrays as
    the files ``tangle generate`` writes.
    """
    return _core.generate(spec, seed, sensor)


def scenes(spec, count, seed=None, threads=1):
    """Yield ``count`` scenes in memory, for training loops (no files).

    Scene ``i`` has the seed ``tangle dataset`` gives it (``SubSeed(seed, kSeedScene, i)``,
    ``seed`` defaulting to the spec's), so the scenes equal the dataset's. ``threads`` scenes
    are generated in parallel at a time; the order and the bytes do not depend on it.
    """
    if not isinstance(count, int) or count < 0:
        raise ValueError("count: expected an integer >= 0, got %r" % (count,))
    if not isinstance(threads, int) or threads < 1:
        raise ValueError("threads: expected an integer >= 1, got %r" % (threads,))
    master = _core._spec_seed(spec) if seed is None else seed
    for start in range(0, count, threads):
        seeds = [_core._scene_seed(master, i) for i in range(start, min(count, start + threads))]
        for scene in _core._generate_batch(spec, seeds, threads):
            yield scene


def load_scene(dir):
    """Read a scene folder written by ``tangle generate`` (truth, spec, cloud, images)."""
    return _core.load_scene(_os.fspath(dir))


def render(truth, sensor=None, seed=None):
    """Render a ground truth (tubes and poses fixed) with a sensor, like ``tangle render``.

    ``truth`` is a :class:`Scene`, a truth dict (``scene.truth``), or a path to truth.json or
    to a scene folder; ``sensor`` a preset name or file (default: the truth's sensor);
    ``seed`` the noise seed (default 1).
    """
    if not isinstance(truth, (dict, Scene)):
        truth = _os.fspath(truth)
    return _core.render(truth, sensor, 1 if seed is None else seed)


def read_cloud(path, units="auto"):
    """Read a PLY or PCD cloud (organized or not) into metres; ``units`` is m, mm or auto."""
    return _core.read_cloud(_os.fspath(path), units)


def perceive(cloud, pipeline="organized", params=None):
    """Perceive tubes in a cloud with a built-in pipeline (``"organized"`` or ``"paper"``).

    ``cloud`` is a :class:`Scene`, a :class:`Cloud` or a float array H x W x 3 (NaN =
    missing) or N x 3, in metres, camera frame. ``params`` is a parameter file (JSON).
    """
    return _core.perceive(cloud, pipeline, None if params is None else _os.fspath(params))


def tubes(source):
    """Tubes from a tubes.json path or dict (validated as ``tangle evaluate`` does)."""
    if not isinstance(source, (dict, Tubes)):
        source = _os.fspath(source)
    return _core._tubes_from(source)


def evaluate(scene, tubes):
    """Score perceived tubes against a scene's ground truth; returns metrics.json as a Record.

    ``scene`` is a :class:`Scene` or a scene folder; ``tubes`` a :class:`Tubes`, a tubes.json
    dict, or its path. Tubes without point indices, or with indices into another copy of
    the cloud, are scored from their cylinders (docs/external_pipelines.md).
    """
    if not isinstance(scene, Scene):
        scene = _os.fspath(scene)
    if not isinstance(tubes, (dict, Tubes)):
        tubes = _os.fspath(tubes)
    return _loads(_core._evaluate(scene, tubes))
