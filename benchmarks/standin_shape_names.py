"""Does the stand-in CLIP tell the kit shapes (or household objects) apart on the benchmark's own scenes?

Run: ``.venv/bin/python benchmarks/standin_shape_names.py [--task packing-shapes] [--split val]
[--names shapes|objects] [--episodes 20] [--clip-checkpoint builtin] [--out sheet.png]``.

For the first episodes of a split, every scene object that has a kit shape (``--names objects``: every
household object, e.g. ``--task packing-objects-seq``) is named among the 20 kit shape names (the 40
object names) two ways: by MaskCLIP's dense map (each name's cosine map averaged over the object) and by
CLIP's pooled embedding of a square crop around the object (resized to the model's input size), the
way CLIP classifies a whole image. The simulator's segmentation only says where each object is and what
it is, to score the names; neither way of naming reads anything but pixels. Prints top-1 accuracy of
each (chance: one over the names), and how often the scene object a name present in the scene scores
highest is one that it names (what a program's filter needs; chance: its share of the scene's
objects), and writes a sheet of crops with both names. Issue 31's diagnosis of the missed packing-shapes
target: if the crops are named no better than the dense map, the stand-in does not know
the shapes as the benchmark renders them, and a finer dense path would not help.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from PIL import Image, ImageDraw

from progport.backends.grounding.maskclip.config import MaskCLIPConfig
from progport.backends.grounding.maskclip.grounder import MaskCLIPGrounder
from progport.backends.grounding.maskclip.preprocess import to_heightmap
from progport.core.records import ObjectInfo
from progport.core.vocabulary import SHAPES, TEST_OBJECTS, TEST_SHAPES, TRAIN_OBJECTS
from progport.tasks.env import TabletopEnv
from progport.tasks.seeds import split_seed

MARGIN = 1.3  # crop side over the object's longer side
TILE = 96  # pixels per crop in the sheet
NAMES = {  # what is named: the candidate names, the unseen ones, and an object's true name
    "shapes": (SHAPES, TEST_SHAPES, lambda o: o.shape),
    "objects": ((*TRAIN_OBJECTS, *TEST_OBJECTS), TEST_OBJECTS, lambda o: o.name),
}


def truth(kind: str, info: ObjectInfo) -> str | None:
    """The object's name among ``kind``'s names, or None when it has none of them."""
    names, _, name_of = NAMES[kind]
    name = name_of(info)
    return name if name in names else None


def crop(rgb: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """A square crop of ``rgb`` centred on ``mask``'s box, padded with the table's colour."""
    rows, cols = np.nonzero(mask)
    side = int(MARGIN * max(np.ptp(rows), np.ptp(cols))) + 4
    centre_r, centre_c = (rows.min() + rows.max()) // 2, (cols.min() + cols.max()) // 2
    table = np.median(rgb[~mask], axis=0).astype(np.uint8)
    out = np.tile(table, (side, side, 1))
    r0, c0 = centre_r - side // 2, centre_c - side // 2
    lo_r, hi_r = max(r0, 0), min(r0 + side, rgb.shape[0])
    lo_c, hi_c = max(c0, 0), min(c0 + side, rgb.shape[1])
    out[lo_r - r0 : hi_r - r0, lo_c - c0 : hi_c - c0] = rgb[lo_r:hi_r, lo_c:hi_c]
    return out


def crop_embeddings(grounder: MaskCLIPGrounder, crops: list[np.ndarray]) -> torch.Tensor:
    """(N, D) unit pooled CLIP embeddings of the crops at the model's own input size."""
    size = getattr(grounder.model.visual, "image_size", 224)
    side = int(size[0]) if isinstance(size, tuple | list) else int(size)
    mean = torch.tensor(grounder.mean)[None, :, None, None]
    std = torch.tensor(grounder.std)[None, :, None, None]
    images = torch.cat(
        [
            F.interpolate(torch.tensor(c).permute(2, 0, 1)[None].float() / 255, size=(side, side),
                          mode="bilinear", align_corners=False)
            for c in crops
        ]
    )  # fmt: skip
    with torch.inference_mode():
        return F.normalize(grounder.model.encode_image((images - mean) / std), dim=-1)  # type: ignore[attr-defined]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="packing-shapes")
    parser.add_argument("--split", default="val")
    parser.add_argument("--names", choices=sorted(NAMES), default="shapes")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--clip-checkpoint", default="builtin")
    parser.add_argument("--out", type=Path, default=Path("standin-shape-names.png"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    grounder = MaskCLIPGrounder.from_config(MaskCLIPConfig(pretrained=args.clip_checkpoint))
    names, unseen_names = list(NAMES[args.names][0]), NAMES[args.names][1]
    text = grounder.text_embeddings(names)
    env = TabletopEnv(args.task, split=args.split, privileged=True)
    found: list[tuple[str, str, str, np.ndarray]] = []  # (truth, dense name, crop name, crop)
    picked: dict[str, list[bool]] = {"dense map": [], "pooled crop": []}  # per name in a scene: right object?
    chance: list[float] = []
    try:
        for k in range(args.episodes):
            env.begin(split_seed(args.split, k))
            obs, privileged = env.current()
            cosine = to_heightmap(grounder.cosine([obs.rgb], names), obs.rgb.shape[:2])[0]  # (N, H, W)
            objects = [(truth(args.names, o), privileged.segm == o.id) for o in privileged.objects.values()]
            objects = [(name, mask) for name, mask in objects if name is not None and mask.any()]
            crops = [crop(obs.rgb, mask) for _, mask in objects]
            by_crops = crop_embeddings(grounder, crops) @ text.T if crops else torch.empty(0, len(names))
            by_dense = torch.stack([cosine[:, torch.from_numpy(mask)].mean(dim=1) for _, mask in objects]) \
                if objects else torch.empty(0, len(names))  # fmt: skip
            for (name, _), image, dense, by_crop in zip(objects, crops, by_dense, by_crops, strict=True):
                found.append((str(name), names[int(dense.argmax())], names[int(by_crop.argmax())], image))
            for name in {name for name, _ in objects}:  # which of the scene's objects each name points at
                column, owners = names.index(str(name)), [n == name for n, _ in objects]
                picked["dense map"].append(owners[int(by_dense[:, column].argmax())])
                picked["pooled crop"].append(owners[int(by_crops[:, column].argmax())])
                chance.append(sum(owners) / len(owners))
    finally:
        env.close()
    for label, index in (("dense map", 1), ("pooled crop", 2)):
        right = [f[0] == f[index] for f in found]
        unseen = [f[0] == f[index] for f in found if f[0] in unseen_names]
        print(f"{args.task} {args.split}, {len(found)} objects in {args.episodes} episodes: {label} top-1 "
              f"{100 * np.mean(right):.1f}% (unseen names {100 * np.mean(unseen) if unseen else float('nan'):.1f}% "
              f"of {len(unseen)}; chance {100 / len(names):.1f}%); the scene's object a present name scores "
              f"highest is one it names: {100 * np.mean(picked[label]):.1f}% of {len(picked[label])} "
              f"(chance {100 * np.mean(chance):.1f}%)")  # fmt: skip
    write_sheet(args.out, found[:48])
    print(f"written: {args.out}")


def write_sheet(path: Path, found: list[tuple[str, str, str, np.ndarray]]) -> None:
    """Crops in rows of 8, each with its true name, the dense map's name and the crop's."""
    per_row, label_h = 8, 36
    rows = max(1, (len(found) + per_row - 1) // per_row)
    sheet = Image.new("RGB", (per_row * TILE, rows * (TILE + label_h)), "white")
    draw = ImageDraw.Draw(sheet)
    for i, (truth, dense, by_crop, image) in enumerate(found):
        x, y = (i % per_row) * TILE, (i // per_row) * (TILE + label_h)
        sheet.paste(Image.fromarray(image).resize((TILE, TILE), Image.Resampling.NEAREST), (x, y))
        for line, (text, right) in enumerate(((truth, True), (f"d: {dense}", dense == truth),
                                              (f"c: {by_crop}", by_crop == truth))):  # fmt: skip
            draw.text((x + 2, y + TILE + 1 + 11 * line), text[:18], fill="black" if right else "red")
    sheet.save(path)


if __name__ == "__main__":
    main()
