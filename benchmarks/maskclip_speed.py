"""Milliseconds per MaskCLIP dense forward (ViT-B/16 and RN50, random weights) at the heightmap's 160x320.

Run: ``.venv/bin/python benchmarks/maskclip_speed.py [--repeats 5] [--threads N] [--device cpu] [--text]``.
Random weights cost exactly what real ones do; nothing is downloaded. ``--text`` also times one
85-template prompt ensemble (what each new concept costs before it is cached).
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import open_clip
import torch

from progport.backends.grounding.maskclip.config import RN50, VIT_B16, MaskCLIPConfig
from progport.backends.grounding.maskclip.dense import dense_encoder
from progport.backends.grounding.maskclip.loading import build_architecture, resolve_device
from progport.backends.grounding.maskclip.prompts import TEMPLATE_SETS, prompt_ensemble


def time_ms(run: Callable[[], object], repeats: int) -> list[float]:
    """Wall-clock milliseconds of ``repeats`` calls of ``run`` after one warm-up call."""
    run()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append((time.perf_counter() - start) * 1000.0)
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=0, help="torch CPU threads (0 = torch's default)")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--batch", type=int, default=1)
    parser.add_argument("--text", action="store_true", help="also time one 85-template prompt ensemble")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    device = resolve_device(args.device)
    print(
        f"torch {torch.__version__}, device {device}, {torch.get_num_threads()} CPU threads, batch {args.batch}"
    )
    images = torch.randn(args.batch, 3, 160, 320, generator=torch.Generator().manual_seed(0)).to(device)
    square = torch.randn(args.batch, 3, 224, 224, generator=torch.Generator().manual_seed(0)).to(device)
    templates = TEMPLATE_SETS.get("maskclip85")
    for name in (VIT_B16, RN50):
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(0)
            model = build_architecture(MaskCLIPConfig(clip_model=name)).to(device).eval()
        encoder = dense_encoder(model.visual).to(device).eval()

        def forward(encoder: torch.nn.Module = encoder) -> None:
            with torch.inference_mode():
                encoder(images)
            if device.type == "cuda":
                torch.cuda.synchronize()

        with torch.inference_mode():
            shape = tuple(encoder(images).shape[1:])
        times = time_ms(forward, args.repeats)
        print(
            f"{name:20s} dense forward 160x320 -> {shape}: median {statistics.median(times):.1f} ms, "
            f"min {min(times):.1f} ms over {args.repeats} runs"
        )

        def baseline(model: open_clip.CLIP = model) -> None:
            with torch.inference_mode():
                model.encode_image(square)
            if device.type == "cuda":
                torch.cuda.synchronize()

        base = time_ms(baseline, args.repeats)
        print(
            f"{name:20s} open_clip encode_image 224x224 (baseline): median {statistics.median(base):.1f} ms"
        )
        if args.text:
            tokenizer = open_clip.get_tokenizer(name)

            def ensemble(
                model: open_clip.CLIP = model, tokenizer: Callable[..., torch.Tensor] = tokenizer
            ) -> None:
                prompt_ensemble(model.encode_text, tokenizer, ["blue"], templates, device)

            text_times = time_ms(ensemble, max(1, args.repeats // 2))
            print(
                f"{name:20s} 85-template text ensemble: median {statistics.median(text_times):.0f} ms per concept"
            )


if __name__ == "__main__":
    main()
