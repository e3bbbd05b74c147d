"""One material of ``brdfz bench -j N`` in a worker process.

Each worker builds its own methods and scenes once, from the settings the command sends it
(``start_worker``): ONNX Runtime sessions and Mitsuba scenes cannot be sent, and the scenes'
lights are computed from the environments by the same code, so every worker scores a material
exactly as the command's own process would.
"""

from __future__ import annotations

from dataclasses import dataclass

_WORKER: dict = {}  # this worker's methods (MethodState list), scenes, options, log lines


@dataclass(frozen=True)
class BenchSpec:
    methods: list  # names of the methods the command could build
    pca_k: tuple
    reference_path: str | None
    materials: tuple  # names of every material of the run (a library's size depends on them)
    verbose: int
    options: dict  # BenchContext.options without its cached objects
    envmaps: list  # Envmap
    bench_options: object  # BenchOptions
    total: int


def start_worker(spec: BenchSpec) -> None:
    from ..bench.methods import BenchContext, MethodUnavailable, build_method
    from ..bench.material import MethodState, build_scenes

    lines: list = []
    ctx = BenchContext(pca_k=spec.pca_k, reference_path=spec.reference_path, materials=spec.materials,
                       log=lines.append if spec.verbose else (lambda m: None), verbose=spec.verbose,
                       options=dict(spec.options))
    states = []
    for name in spec.methods:
        st = MethodState(name)
        try:
            st.method = build_method(name, ctx)
        except MethodUnavailable as e:  # reported with each of this worker's materials
            st.skipped = e.message
        states.append(st)
    if spec.bench_options.renderer == "mitsuba":
        from ..mitsuba import import_mitsuba
        from .workers import cap_drjit_threads

        import_mitsuba()
        cap_drjit_threads()
    scenes = build_scenes(spec.envmaps, spec.bench_options)  # their messages are the command's, printed once
    _WORKER.update(states=states, lines=lines, spec=spec, scenes=scenes)


def bench_job(task):
    from ..bench.material import bench_material

    index, material = task
    spec, lines = _WORKER["spec"], _WORKER["lines"]
    lines.clear()
    # Methods this worker already dropped (or could not build): the command skips them from the
    # first material that says so, as one process running the materials in order would.
    unavailable = {st.name: st.skipped for st in _WORKER["states"] if st.method is None and st.skipped}
    run = bench_material(material, index, spec.total, _WORKER["states"], _WORKER["scenes"], spec.bench_options,
                         lines.append)
    run.unavailable = {**unavailable, **run.unavailable}
    run.lines = list(lines)
    return run
