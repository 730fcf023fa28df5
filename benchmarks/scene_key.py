"""What keying a scene by what Mitsuba loaded costs (issue 'No silently wrong result': under 5 % of a render).

On the lab bench scene (scenes/lab_bench.yaml: scenes/lab/lab_bench.xml and its mesh): camsim's load
(``renderer.user_scene.load``: Mitsuba's parser, transforms and instantiation, plus the digest of the parsed state
and of every file it read) against ``mi.load_file(..., optimize=False)`` (the same load without the digest, the
baseline), and the digest alone, against one film of the scene's view 0 at its own size, sampler and 16 spp (one
pass of the pilot of its spp: auto, the smallest render a lab-bench run makes), with that render's throughput in
Mrays/s.
Interleaved repeats, medians.

    .venv/bin/python benchmarks/scene_key.py [REPEATS]
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
ROOT = Path(__file__).resolve().parents[1]


def main(repeats: int = 5) -> int:
    from _timing import interleaved_medians

    from camsim import assemble, capture, config, seeds
    from camsim.renderer import user_scene, variant

    mi = variant.select()
    xml = str(ROOT / "scenes" / "lab" / "lab_bench.xml")
    cfg = config.load(ROOT / "scenes" / "lab_bench.yaml")
    asm = assemble.assemble(cfg)
    camera = capture.Camera.create(asm)
    view = asm.views[0]
    spp = 16
    camera.render_pass(asm.lens, view.R, view.t, spp, 1, cfg.sensor.exposure_time_s)  # compile the kernels once
    state = {}

    def digest_only(k):
        parser = mi.parser
        conf = parser.ParserConfig(mi.variant())
        conf.merge_meshes = False
        st = parser.parse_file(conf, xml)
        parser.transform_all(conf, st)
        t0 = time.perf_counter()
        user_scene._loaded_digest(mi, st, mi.file_resolver())
        state.setdefault("digest", []).append(time.perf_counter() - t0)

    t = interleaved_medians({
        "mi.load_file (baseline)": lambda k: mi.load_file(xml, optimize=False),
        "user_scene.load (with the digest)": lambda k: user_scene.load(mi, xml, None),
        "parse + digest": digest_only,
        "render": lambda k: camera.render_pass(asm.lens, view.R, view.t, spp,
                                                       seeds.render_seed(cfg.seed, 100 + k),
                                                       cfg.sensor.exposure_time_s),
    }, repeats)
    digest = sorted(state["digest"])[len(state["digest"]) // 2]
    w, h = asm.lens.resolution
    render = t["render"]
    print(f"lab bench scene, {w}x{h} px, view 0, {spp} spp; {repeats} interleaved repeats, medians "
          f"({mi.variant()})")
    for name, seconds in t.items():
        print(f"  {name:36s} {seconds * 1e3:9.2f} ms")
    print(f"  {'digest alone':36s} {digest * 1e3:9.2f} ms")
    print(f"render throughput: {w * h * spp / render / 1e6:.2f} Mrays/s")
    extra = t["user_scene.load (with the digest)"] - t["mi.load_file (baseline)"]
    ratio = t["user_scene.load (with the digest)"] / t["mi.load_file (baseline)"]
    print(f"the load with its digest / mi.load_file: {ratio:.3f}x; "
          f"its extra time {extra * 1e3:.2f} ms, the digest alone {digest * 1e3:.2f} ms = "
          f"{100 * digest / render:.3f} % of one {spp}-spp render (limit 5 %)")
    return 0


if __name__ == "__main__":
    sys.exit(main(int(sys.argv[1]) if len(sys.argv) > 1 else 5))
