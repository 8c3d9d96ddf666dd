"""Does a metric-scale look at each frontier tell a 1-5 m² pocket from a finished corner?

Development check of issue 15 (the question and its gate were written before any figure:
docs/model-experiments.md, "Frontier patches"). Two steps, both resumable:

    python benchmarks/bench_frontier_patches.py extract --data RT/data/reference RT/data/front-180 \\
        RT/data/coarse-utility --envs RT/envs --cache C [--workers 2]
    python benchmarks/bench_frontier_patches.py cv --cache C [--folds 5] [--seed 2026] [--cross-fit]
        [--eval-extra CASES] [--out F]
    python benchmarks/bench_frontier_patches.py apply --cache C --eval-cache V --save PREFIX [--cross-fit]

``extract``: for every snapshot of every run file, the shipped model's ``p_explored`` and Â, the
reference label, and for each frontier group of the map (free cells with an unknown 4-neighbour,
8-connected; the ``max_groups`` longest) a patch of ``patch_m`` × ``patch_m`` metres at
``cell_m`` per pixel centred on the group (channels: share of free cells, share of occupied
cells, this group's frontier cells), its length in metres and its target: the area of the largest
DBSCAN cluster of the label rule (still-unknown ground-truth free cells) that touches the group.
One ``.npz`` per run file under ``--cache``.

``cv``: grouped k-fold cross-validation by building (``mapcomplete.evaluation.realdata
.buildings_by_env``): per fold a small CNN learns "the group's pocket is over β" on the other
folds' groups, predicts every group of the held-out maps, and a logistic combiner of
``logit p_shipped`` and ``logit max_g q_g`` (fitted on the training folds' maps) decides; the
baselines are the shipped p as it is and the same combiner on ``logit p_shipped`` alone. Prints
one JSON object (pooled, per source, per data set; per-group AUC of the CNN and of the group's
length alone); ``--eval-extra`` judges a second cache (case maps of the same buildings) held out
by the same folds. ``apply``: the net and combiner trained on every map of ``--cache`` (the
training floors), saved under ``--save``, and judged once on ``--eval-cache`` (for a validation
read; not run for the 2026-12-24 candidates, which stopped at the gate). Torch is used here, in a
benchmark, not in the package's layers below ``model``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import emit  # noqa: E402

PATCH_M = 6.4
CELL_M = 0.1
MAX_GROUPS = 24


def _env_path(envs: Path, name: str, resolution_m: float) -> Path:
    sub = envs / f"res-{resolution_m:g}"
    return (sub if sub.is_dir() else envs) / f"{name}.yaml"


def frontier_groups(cells: np.ndarray, resolution_m: float, *, beta_m2: float = 1.0) -> tuple[np.ndarray, int]:
    """8-connected groups of free cells with a 4-neighbour in a *significant* unknown region
    (outside the array counts as one): ``(labels int32 [rows, cols], n)``. An 8-connected unknown
    component that does not touch the array's edge and holds at most ``beta_m2`` can never hold a
    label cluster over β (a DBSCAN cluster of ε = 1.5 cells lies inside one such component), so
    the frontier cells that see only such specks are left out: a SLAM map's speckle would
    otherwise join a room's free cells into one frontier group."""
    from scipy import ndimage

    from mapcomplete.grid import Cell

    unk = cells == int(Cell.UNKNOWN)
    comp, m = ndimage.label(unk, structure=np.ones((3, 3), bool))
    if m:
        sizes = np.bincount(comp.ravel(), minlength=m + 1).astype(np.float64) * resolution_m ** 2
        edge = np.zeros(m + 1, bool)
        edge[np.unique(np.concatenate([comp[0], comp[-1], comp[:, 0], comp[:, -1]]))] = True
        small = (sizes <= beta_m2) & ~edge
        small[0] = False
        unk = unk & ~small[comp]
    unk = np.pad(unk, 1, constant_values=True)
    near = unk[:-2, 1:-1] | unk[2:, 1:-1] | unk[1:-1, :-2] | unk[1:-1, 2:]
    front = (cells == int(Cell.FREE)) & near
    labels, n = ndimage.label(front, structure=np.ones((3, 3), bool))
    return labels.astype(np.int32), int(n)


def group_pocket_m2(labels: np.ndarray, n: int, clusters: np.ndarray, resolution_m: float) -> np.ndarray:
    """Area (m²) of the largest cluster (``clusters`` int [rows, cols], -1 none) 8-adjacent to
    each group 1..n (index 0 unused)."""
    out = np.zeros(n + 1)
    if n == 0 or (clusters < 0).all():
        return out
    sizes = np.bincount(clusters[clusters >= 0]).astype(np.float64) * resolution_m ** 2
    cp = np.pad(clusters, 1, constant_values=-1)
    h, w = labels.shape
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            if dr == 0 and dc == 0:
                continue
            nb = cp[1 + dr:1 + dr + h, 1 + dc:1 + dc + w]
            sel = (labels > 0) & (nb >= 0)
            if sel.any():
                np.maximum.at(out, labels[sel], sizes[nb[sel]])
    return out


def patches_of(cells: np.ndarray, labels: np.ndarray, groups: np.ndarray, resolution_m: float, *,
               patch_m: float = PATCH_M, cell_m: float = CELL_M) -> np.ndarray:
    """uint8 [len(groups), 3, P, P] patches (P = patch_m / cell_m) centred on each group's cell
    nearest its centroid: share of free, share of occupied (0-255), the group's cells (0/255)."""
    from mapcomplete.grid import Cell

    # k x k cells pooled to a pixel: k = 2 at 0.05 m, 1 at 0.1 m
    k = max(1, int(round(cell_m / resolution_m)))
    p = int(round(patch_m / cell_m))
    half = p * k // 2
    pad_c = np.pad(cells, half, constant_values=int(Cell.UNKNOWN))
    pad_l = np.pad(labels, half)
    from scipy import ndimage

    objs = ndimage.find_objects(labels)
    out = np.zeros((len(groups), 3, p, p), np.uint8)
    for j, g in enumerate(groups):
        sl = objs[g - 1]
        rr, cc = np.nonzero(labels[sl] == g)
        rr, cc = rr + sl[0].start, cc + sl[1].start
        i = int(np.argmin((rr - rr.mean()) ** 2 + (cc - cc.mean()) ** 2))
        r0, c0 = int(rr[i]), int(cc[i])  # padded index of the window's top-left = r0, c0
        win = pad_c[r0:r0 + p * k, c0:c0 + p * k]
        lab = pad_l[r0:r0 + p * k, c0:c0 + p * k] == g
        free = (win == int(Cell.FREE)).reshape(p, k, p, k).mean(axis=(1, 3))
        occ = (win == int(Cell.OCCUPIED)).reshape(p, k, p, k).mean(axis=(1, 3))
        mine = lab.reshape(p, k, p, k).any(axis=(1, 3))
        out[j, 0] = np.round(free * 255)
        out[j, 1] = np.round(occ * 255)
        out[j, 2] = mine * 255
    return out


def _extract(job: tuple[str, str, str, str]) -> str:
    run_file, envs, cache, tag = job
    out = Path(cache) / f"{tag}__{Path(run_file).parent.name}__{Path(run_file).stem}.npz"
    if out.exists():
        return str(out)
    from mapcomplete.dataset.labels import LabelRule, dbscan_grid_labels
    from mapcomplete.dataset.store import read_run
    from mapcomplete.envs import load_environment
    from mapcomplete.grid import Cell
    from mapcomplete.model.infer import CompletenessEstimator

    est = CompletenessEstimator.load(None)
    rule = LabelRule()
    rec = read_run(run_file)
    env = load_environment(_env_path(Path(envs), rec.env, rec.resolution_m))
    r0, r1, c0, c1 = (int(v) for v in rec.extra["crop"])
    truth = env.free_mask[r0:r1, c0:c1]
    res = rec.resolution_m
    maps: dict[str, list[Any]] = {k: [] for k in ("snapshot", "explored", "area_fraction", "p", "area_hat", "n_groups",
                                                  "max_target_all_m2", "max_target_kept_m2")}
    g_map, g_len, g_target, g_patch = [], [], [], []
    for i in range(rec.n_snapshots):
        g = rec.grid(i)
        if not g.known_mask.any():
            continue
        pred = est.predict(g)
        cells = g.cells
        labels, n = frontier_groups(cells, res, beta_m2=rule.beta_m2)
        mask = truth & (cells == int(Cell.UNKNOWN))
        clusters = (dbscan_grid_labels(mask, eps_cells=rule.eps_for(res) / res, min_samples=rule.min_samples)
                    if mask.any() else np.full(cells.shape, -1, np.int32))
        target = group_pocket_m2(labels, n, clusters, res)
        counts = np.bincount(labels.ravel(), minlength=n + 1)
        order = np.argsort(-counts[1:], kind="stable")[:MAX_GROUPS] + 1
        m = len(maps["snapshot"])
        maps["snapshot"].append(i)
        maps["explored"].append(bool(rec.explored[i]))
        maps["area_fraction"].append(float(rec.area_fraction[i]))
        maps["p"].append(float(pred.p_explored))
        maps["area_hat"].append(float(pred.area_fraction))
        maps["n_groups"].append(n)
        maps["max_target_all_m2"].append(float(target.max()))
        maps["max_target_kept_m2"].append(float(target[order].max()) if len(order) else 0.0)
        if len(order):
            g_map.extend([m] * len(order))
            g_len.extend((counts[order] * res).tolist())
            g_target.extend(target[order].tolist())
            g_patch.append(patches_of(cells, labels, order, res))
    arrays = {k: np.asarray(v) for k, v in maps.items()}
    arrays.update(g_map=np.asarray(g_map, np.int32), g_len_m=np.asarray(g_len, np.float32),
                  g_target_m2=np.asarray(g_target, np.float32),
                  g_patch=(np.concatenate(g_patch) if g_patch else np.zeros((0, 3, 64, 64), np.uint8)),
                  env=np.asarray(rec.env), run=np.asarray(rec.run), resolution_m=np.asarray(res),
                  data=np.asarray(tag))
    tmp = out.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    tmp.replace(out)
    return str(out)


def cmd_extract(args: argparse.Namespace) -> None:
    Path(args.cache).mkdir(parents=True, exist_ok=True)
    jobs = []
    for d in args.data:
        tag = Path(d).name
        for f in sorted((Path(d) / "runs").glob("*/*.npz")):
            jobs.append((str(f), args.envs, args.cache, tag))
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers, mp_context=get_context("spawn")) as pool:
        done = list(pool.map(_extract, jobs, chunksize=1))
    print(f"{len(done)} run files in {time.perf_counter() - t0:.0f} s", file=sys.stderr)


# ------------------------------------------------------------------------------------------ cv
def _load_cache(cache: str) -> dict[str, Any]:
    from mapcomplete.evaluation.realdata import buildings_by_env

    b_of = buildings_by_env()
    M: dict[str, list[Any]] = {k: [] for k in ("explored", "area_fraction", "p", "area_hat", "building",
                                               "source", "data", "env")}
    G: dict[str, list[Any]] = {k: [] for k in ("map", "len", "target", "patch")}
    offset = 0
    for f in sorted(Path(cache).glob("*.npz")):
        if f.name.endswith(".tmp.npz"):
            continue
        z = np.load(f)
        n = len(z["p"])
        env = str(z["env"])
        M["explored"].append(z["explored"])
        M["area_fraction"].append(z["area_fraction"])
        M["p"].append(z["p"])
        M["area_hat"].append(z["area_hat"])
        M["building"].extend([b_of[env]] * n)
        M["source"].extend([env.split("-")[0]] * n)
        M["data"].extend([str(z["data"])] * n)
        M["env"].extend([env] * n)
        G["map"].append(z["g_map"] + offset)
        G["len"].append(z["g_len_m"])
        G["target"].append(z["g_target_m2"])
        G["patch"].append(z["g_patch"])
        offset += n
    maps = {k: (np.concatenate(v) if k in ("explored", "area_fraction", "p", "area_hat") else np.asarray(v))
            for k, v in M.items()}
    groups = {k: np.concatenate(v) for k, v in G.items()}
    return {"maps": maps, "groups": groups}


def _net(torch: Any) -> Any:
    nn = torch.nn

    def block(i: int, o: int, stride: int = 1, kernel: int = 3) -> Any:
        return nn.Sequential(nn.Conv2d(i, o, kernel, stride=stride, padding=kernel // 2, bias=False),
                             nn.BatchNorm2d(o), nn.ReLU(inplace=True))

    class PatchNet(nn.Module):
        """64 px -> 32 (5 x 5 stride 2) -> 16 -> 8 -> 4, global mean and max, + log1p(length)."""

        def __init__(self) -> None:
            super().__init__()
            self.body = nn.Sequential(block(3, 16, 2, 5), block(16, 32), nn.MaxPool2d(2),
                                      block(32, 48), nn.MaxPool2d(2), block(48, 64), nn.MaxPool2d(2))
            self.head = nn.Sequential(nn.Linear(129, 64), nn.ReLU(inplace=True), nn.Linear(64, 1))

        def forward(self, x: Any, length: Any) -> Any:
            f = self.body(x * 2.0 - 1.0)
            z = torch.cat([f.mean(dim=(2, 3)), f.amax(dim=(2, 3)), length[:, None]], dim=1)
            return self.head(z)[:, 0]

    return PatchNet()


def _to_tensor(torch: Any, patch: np.ndarray, length: np.ndarray) -> tuple[Any, Any]:
    x = torch.from_numpy(patch.astype(np.float32) / 255.0)
    ln = torch.from_numpy(np.log1p(length.astype(np.float32)))
    return x, ln


def _train_patch_net(torch: Any, patch: np.ndarray, length: np.ndarray, y: np.ndarray, *, epochs: int,
                     rng: np.random.Generator, batch: int = 128) -> Any:
    net = _net(torch)
    opt = torch.optim.Adam(net.parameters(), lr=2e-3)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=2e-3, total_steps=epochs * math.ceil(len(y) / batch))
    lossf = torch.nn.BCEWithLogitsLoss()
    net.train()
    for _ in range(epochs):
        order = rng.permutation(len(y))
        for s in range(0, len(y), batch):
            idx = np.sort(order[s:s + batch])
            x, ln = _to_tensor(torch, patch[idx], length[idx])
            k = int(rng.integers(4))
            x = torch.rot90(x, k, dims=(2, 3))
            if rng.random() < 0.5:
                x = torch.flip(x, dims=(3,))
            opt.zero_grad()
            loss = lossf(net(x, ln), torch.from_numpy(y[idx].astype(np.float32)))
            loss.backward()
            opt.step()
            sched.step()
    net.eval()
    return net


def _predict(torch: Any, net: Any, patch: np.ndarray, length: np.ndarray, batch: int = 512) -> np.ndarray:
    out = []
    with torch.no_grad():
        for s in range(0, len(length), batch):
            x, ln = _to_tensor(torch, patch[s:s + batch], length[s:s + batch])
            out.append(torch.sigmoid(net(x, ln)).numpy())
    return np.concatenate(out) if out else np.zeros(0, np.float32)


def _logit(p: np.ndarray) -> np.ndarray:
    q = np.clip(p, 1e-4, 1 - 1e-4)
    return np.log(q / (1 - q))


def _auc(y: np.ndarray, s: np.ndarray) -> float | None:
    from sklearn.metrics import roc_auc_score

    return round(float(roc_auc_score(y, s)), 4) if 0 < y.sum() < len(y) else None


def _figures(explored: np.ndarray, p: np.ndarray, theta: float = 0.5) -> dict[str, Any]:
    call = p >= theta
    n = len(p)
    return {"maps": int(n), "accuracy": round(float((call == explored).mean()), 4),
            "fe_share": round(float((call & ~explored).mean()), 4),
            "fn_share": round(float((~call & explored).mean()), 4)}


def _start(args: argparse.Namespace) -> tuple[Any, float, dict[str, Any], dict[str, Any], np.ndarray]:
    """torch seeded and threaded, the start time, the cache's maps and groups, the groups' labels."""
    import torch

    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads)
    t0 = time.perf_counter()
    d = _load_cache(args.cache)
    return torch, t0, d["maps"], d["groups"], d["groups"]["target"] > 1.0


def cmd_cv(args: argparse.Namespace) -> None:
    from sklearn.linear_model import LogisticRegression
    from sklearn.preprocessing import StandardScaler

    torch, t0, maps, groups, y_g = _start(args)
    buildings = np.asarray(sorted(set(maps["building"])))
    rng = np.random.default_rng(args.seed)
    fold_of_b = dict(zip(rng.permutation(buildings), np.arange(len(buildings)) % args.folds))
    extra = _load_cache(args.eval_extra) if args.eval_extra else None
    if extra is not None:
        missing = sorted(set(extra["maps"]["building"]) - set(fold_of_b))
        if missing:
            raise SystemExit(f"--eval-extra: buildings not in --cache: {missing[:5]}")
        n_x = len(extra["maps"]["p"])
        x_fold = np.asarray([fold_of_b[b] for b in extra["maps"]["building"]])
        x_qmax, x_b2, x_cand = np.zeros(n_x), np.zeros(n_x), np.zeros(n_x)
    fold = np.asarray([fold_of_b[b] for b in maps["building"]])
    g_fold = fold[groups["map"]]
    q_held = np.zeros(len(y_g), np.float32)
    p_b2 = np.zeros(len(fold))
    p_cand = np.zeros(len(fold))
    y = maps["explored"]
    per_fold = []
    for k in range(args.folds):
        tr_maps = fold != k
        # at most `per_map` groups of every training map, drawn with the fold's generator
        frng = np.random.default_rng([args.seed, k])
        tr = _subsample_groups(groups, np.flatnonzero(g_fold != k), args.per_map, frng)
        net = _train_patch_net(torch, groups["patch"][tr], groups["len"][tr], y_g[tr], epochs=args.epochs, rng=frng)
        # held out for fold k's maps; for (at most `fit_maps` of) the training maps, which the
        # combiner is fitted on: in-sample (round 1) or, with --cross-fit, from a net trained on
        # the other half of the training buildings (round 2)
        fit = np.flatnonzero(tr_maps)
        if len(fit) > args.fit_maps:
            fit = np.sort(frng.choice(fit, args.fit_maps, replace=False))
        fit_mask = np.zeros(len(fold), bool)
        fit_mask[fit] = True
        te = g_fold == k
        q_all = np.zeros(len(y_g), np.float32)
        if args.cross_fit:
            te_idx = np.flatnonzero(te)
            q_all[te_idx] = _predict(torch, net, groups["patch"][te_idx], groups["len"][te_idx])
            train_b = np.asarray(sorted(b for b in buildings if fold_of_b[b] != k))
            half_of = dict(zip(np.random.default_rng([args.seed, k]).permutation(train_b),
                               np.arange(len(train_b)) % 2))
            g_half = np.asarray([half_of.get(b, -1) for b in maps["building"]])[groups["map"]]
            for h in (0, 1):
                trh = _subsample_groups(groups, np.flatnonzero(g_half == h), args.per_map, frng)
                net_h = _train_patch_net(torch, groups["patch"][trh], groups["len"][trh], y_g[trh],
                                         epochs=args.epochs, rng=frng)
                other = np.flatnonzero((g_half == 1 - h) & fit_mask[groups["map"]])
                q_all[other] = _predict(torch, net_h, groups["patch"][other], groups["len"][other])
            need = np.flatnonzero(te | fit_mask[groups["map"]])
        else:
            need = np.flatnonzero(te | fit_mask[groups["map"]])
            q_all[need] = _predict(torch, net, groups["patch"][need], groups["len"][need])
        q_held[te] = q_all[te]
        qmax = np.zeros(len(fold))
        np.maximum.at(qmax, groups["map"][need], q_all[need])
        f1 = _logit(maps["p"])[:, None]
        f2 = np.column_stack([_logit(maps["p"]), _logit(qmax)])
        for feats, target in ((f1, p_b2), (f2, p_cand)):
            sc = StandardScaler().fit(feats[fit_mask])
            lr = LogisticRegression(C=1.0 / args.l2 / max(1, int(fit_mask.sum())), max_iter=1000)
            lr.fit(sc.transform(feats[fit_mask]), y[fit_mask])
            target[~tr_maps] = lr.predict_proba(sc.transform(feats[~tr_maps]))[:, 1]
            if extra is not None:  # the extra (case) maps of fold k's buildings, held out the same way
                xm, xg = extra["maps"], extra["groups"]
                sel = x_fold == k
                need_x = np.flatnonzero(sel[xg["map"]])
                if target is p_b2:
                    xq = np.zeros(len(xm["p"]))
                    np.maximum.at(xq, xg["map"][need_x], _predict(torch, net, xg["patch"][need_x], xg["len"][need_x]))
                    x_qmax[sel] = xq[sel]
                xf = (_logit(xm["p"])[:, None] if target is p_b2
                      else np.column_stack([_logit(xm["p"]), _logit(x_qmax)]))
                (x_b2 if target is p_b2 else x_cand)[sel] = lr.predict_proba(sc.transform(xf[sel]))[:, 1]
        per_fold.append({"fold": k, "buildings": int(sum(1 for b in buildings if fold_of_b[b] == k)),
                         "maps": int((~tr_maps).sum()), "train_groups": int(len(tr)),
                         "group_auc_heldout": _auc(y_g[te], q_all[te]),
                         "shipped": _figures(y[~tr_maps], maps["p"][~tr_maps]),
                         "b2": _figures(y[~tr_maps], p_b2[~tr_maps]),
                         "candidate": _figures(y[~tr_maps], p_cand[~tr_maps])})
        print(f"fold {k}: {per_fold[-1]}", file=sys.stderr)

    def block(sel: np.ndarray) -> dict[str, Any]:
        return {"shipped": _figures(y[sel], maps["p"][sel]), "b2": _figures(y[sel], p_b2[sel]),
                "candidate": _figures(y[sel], p_cand[sel])}

    near = maps["area_fraction"] >= 0.7
    figures = {
        "command": " ".join(["python", *sys.argv]),
        "seed": args.seed, "folds": args.folds, "epochs": args.epochs, "per_map": args.per_map, "l2": args.l2, "fit_maps": args.fit_maps,
        "cross_fit": args.cross_fit, "patch_m": PATCH_M, "cell_m": CELL_M, "max_groups": MAX_GROUPS,
        "maps": int(len(y)), "groups": int(len(y_g)), "groups_over_beta": int(y_g.sum()),
        "buildings": int(len(buildings)),
        "pooled": block(np.ones(len(y), bool)),
        "pooled_A_over_alpha": block(near),
        "per_source": {s: block(maps["source"] == s) for s in sorted(set(maps["source"]))},
        "per_data": {s: block(maps["data"] == s) for s in sorted(set(maps["data"]))},
        "group_auc_heldout": {"cnn": _auc(y_g, q_held), "length_alone": _auc(y_g, groups["len"])},
        "per_fold": per_fold,
        "wall_s": round(time.perf_counter() - t0, 1),
    }
    if extra is not None:
        # case maps: explored = corners (a call "explored" is right), not explored = room missing
        xe = extra["maps"]["explored"]

        def case_rates(sel: np.ndarray) -> dict[str, Any]:
            out: dict[str, Any] = {}
            for name, pv in (("shipped", extra["maps"]["p"]), ("b2", x_b2), ("candidate", x_cand)):
                rooms = sel & ~xe
                corners = sel & xe
                out[name] = {"room_missing_called_not_explored": round(float((pv[rooms] < 0.5).mean()), 4) if rooms.any() else None,
                             "corners_called_explored": round(float((pv[corners] >= 0.5).mean()), 4) if corners.any() else None,
                             "rooms": int(rooms.sum()), "corners": int(corners.sum())}
            return out

        figures["eval_extra"] = {"cache": args.eval_extra, "pooled": case_rates(np.ones(len(xe), bool)),
                                 "per_data": {t: case_rates(extra["maps"]["data"] == t)
                                              for t in sorted(set(extra["maps"]["data"]))},
                                 "per_source": {t: case_rates(extra["maps"]["source"] == t)
                                                for t in sorted(set(extra["maps"]["source"]))}}
    emit("frontier_patches_cv", figures, out=args.out)


def _subsample_groups(groups: dict[str, Any], idx: np.ndarray, per_map: int, rng: np.random.Generator) -> np.ndarray:
    """At most ``per_map`` of the groups ``idx`` (sorted) of every map, drawn with ``rng``."""
    bounds = np.flatnonzero(np.diff(groups["map"][idx])) + 1
    return np.concatenate([c if len(c) <= per_map else np.sort(rng.choice(c, per_map, replace=False))
                           for c in np.split(idx, bounds)])


def cmd_apply(args: argparse.Namespace) -> None:
    """Train on every map of ``--cache`` (the training floors), judge on ``--eval-cache``."""
    import pickle

    from sklearn.linear_model import LogisticRegression
    from sklearn.preprocessing import StandardScaler

    torch, t0, maps, groups, y_g = _start(args)
    rng = np.random.default_rng([args.seed, 99])
    tr = _subsample_groups(groups, np.arange(len(y_g)), args.per_map, rng)
    net = _train_patch_net(torch, groups["patch"][tr], groups["len"][tr], y_g[tr], epochs=args.epochs, rng=rng)
    fit = np.arange(len(maps["p"]))
    if len(fit) > args.fit_maps:
        fit = np.sort(rng.choice(fit, args.fit_maps, replace=False))
    fit_mask = np.zeros(len(maps["p"]), bool)
    fit_mask[fit] = True

    def qmax_of(m: dict[str, Any], g: dict[str, Any], sel_maps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        need = np.flatnonzero(sel_maps[g["map"]])
        q = _predict(torch, net, g["patch"][need], g["len"][need])
        qmax = np.zeros(len(m["p"]))
        np.maximum.at(qmax, g["map"][need], q)
        return qmax, q

    if args.cross_fit:
        # the combiner's q's from nets trained on the other half of the buildings (round 2)
        b_list = np.asarray(sorted(set(maps["building"])))
        half_of = dict(zip(np.random.default_rng([args.seed, 98]).permutation(b_list), np.arange(len(b_list)) % 2))
        g_half = np.asarray([half_of[b] for b in maps["building"]])[groups["map"]]
        qmax_tr = np.zeros(len(maps["p"]))
        for h in (0, 1):
            trh = _subsample_groups(groups, np.flatnonzero(g_half == h), args.per_map, rng)
            net_h = _train_patch_net(torch, groups["patch"][trh], groups["len"][trh], y_g[trh], epochs=args.epochs, rng=rng)
            other = np.flatnonzero((g_half == 1 - h) & fit_mask[groups["map"]])
            np.maximum.at(qmax_tr, groups["map"][other], _predict(torch, net_h, groups["patch"][other], groups["len"][other]))
    else:
        qmax_tr, _ = qmax_of(maps, groups, fit_mask)
    y = maps["explored"]
    models = {}
    for name, feats in (("b2", _logit(maps["p"])[:, None]), ("candidate", np.column_stack([_logit(maps["p"]), _logit(qmax_tr)]))):
        sc = StandardScaler().fit(feats[fit_mask])
        lr = LogisticRegression(C=1.0 / args.l2 / max(1, int(fit_mask.sum())), max_iter=1000)
        lr.fit(sc.transform(feats[fit_mask]), y[fit_mask])
        models[name] = (sc, lr)
    Path(args.save).parent.mkdir(parents=True, exist_ok=True)
    torch.save(net.state_dict(), args.save + ".pt")
    with open(args.save + ".combiner.pkl", "wb") as fh:
        pickle.dump({k: (sc.mean_, sc.scale_, lr.coef_, lr.intercept_) for k, (sc, lr) in models.items()}, fh)
    e = _load_cache(args.eval_cache)
    em, eg = e["maps"], e["groups"]
    qmax_e, q_e = qmax_of(em, eg, np.ones(len(em["p"]), bool))
    ye = em["explored"]
    p_e = {"shipped": em["p"]}
    for name, (sc, lr) in models.items():
        feats = _logit(em["p"])[:, None] if name == "b2" else np.column_stack([_logit(em["p"]), _logit(qmax_e)])
        p_e[name] = lr.predict_proba(sc.transform(feats))[:, 1]
    np.savez_compressed(args.save + ".eval.npz", qmax=qmax_e, **{f"p_{k}": v for k, v in p_e.items()})

    def block(sel: np.ndarray) -> dict[str, Any]:
        return {k: _figures(ye[sel], v[sel]) for k, v in p_e.items()}

    figures = {
        "command": " ".join(["python", *sys.argv]),
        "seed": args.seed, "epochs": args.epochs, "per_map": args.per_map, "l2": args.l2, "fit_maps": args.fit_maps,
        "cross_fit": args.cross_fit, "train_maps": int(len(y)), "train_groups": int(len(tr)),
        "combiner": {k: {"coef": lr.coef_.tolist(), "intercept": lr.intercept_.tolist()} for k, (_sc, lr) in models.items()},
        "eval_maps": int(len(ye)), "eval_groups": int(len(q_e)),
        "group_auc": {"cnn": _auc(eg["target"] > 1.0, q_e), "length_alone": _auc(eg["target"] > 1.0, eg["len"])},
        "pooled": block(np.ones(len(ye), bool)),
        "pooled_A_over_alpha": block(em["area_fraction"] >= 0.7),
        "per_source": {s: block(em["source"] == s) for s in sorted(set(em["source"]))},
        "per_data": {s: block(em["data"] == s) for s in sorted(set(em["data"]))},
        "wall_s": round(time.perf_counter() - t0, 1),
    }
    emit("frontier_patches_apply", figures, out=args.out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    e = sub.add_parser("extract")
    e.add_argument("--data", nargs="+", required=True)
    e.add_argument("--envs", required=True)
    e.add_argument("--cache", required=True)
    e.add_argument("--workers", type=int, default=2)
    c = sub.add_parser("cv")
    c.add_argument("--cache", required=True)
    c.add_argument("--folds", type=int, default=5)
    c.add_argument("--seed", type=int, default=2026)
    c.add_argument("--epochs", type=int, default=4)
    c.add_argument("--per-map", type=int, default=6)
    c.add_argument("--l2", type=float, default=1e-2)
    c.add_argument("--fit-maps", type=int, default=3000, help="training maps the combiner is fitted on")
    c.add_argument("--eval-extra", default=None,
                   help="a second cache (e.g. case maps of the same buildings) judged held out by fold")
    c.add_argument("--cross-fit", action="store_true",
                   help="fit the combiner on q's of nets that did not see those maps' buildings")
    c.add_argument("--threads", type=int, default=2)
    c.add_argument("--out", default=None)
    a = sub.add_parser("apply")
    a.add_argument("--cache", required=True, help="training floors' cache")
    a.add_argument("--eval-cache", required=True, help="the floors to judge on")
    a.add_argument("--save", required=True, help="path prefix of the trained net and combiner")
    a.add_argument("--seed", type=int, default=2026)
    a.add_argument("--epochs", type=int, default=4)
    a.add_argument("--per-map", type=int, default=6)
    a.add_argument("--l2", type=float, default=1e-2)
    a.add_argument("--fit-maps", type=int, default=3000)
    a.add_argument("--cross-fit", action="store_true")
    a.add_argument("--threads", type=int, default=2)
    a.add_argument("--out", default=None)
    args = ap.parse_args()
    {"extract": cmd_extract, "cv": cmd_cv, "apply": cmd_apply}[args.cmd](args)


if __name__ == "__main__":
    main()
