"""Embed + cluster + write + read the cluster tree for N = 1k, 10k, 100k, 1M contexts.

The contexts follow dummy-pendulum's laws at size N; the embeddings come from an F1 module
(freshly initialised: the cost of phi_c does not depend on training); clustering is the
default K-means with K chosen by silhouette over 2..4 (silhouettes on a 5000-member sample
above that size); the tree written is the root and its children with all their members and
embeddings, then read back. Target: 1M (ctxtree's largest N) end to end <= 10 s on 2 CPUs.
The process's CPU seconds are recorded beside the wall time (one thread: on a machine shared
with other work the wall time grows, the CPU time much less).

    python bench/tree_scale.py [--repeats 3]
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import torch
import yaml

from ctxtree.config.tree import ClusteringConfig
from ctxtree.envs import env_config, make_env
from ctxtree.envs.contexts import sample_contexts
from ctxtree.job import parse_job
from ctxtree.training.algorithm import module_spec
from ctxtree.tree.clustering import partition
from ctxtree.tree.node import NodeRecord
from ctxtree.tree.store import NodeEmbeddings, TreeState, TreeStore

from common import bench_parser, write_result

torch.set_num_threads(1)
JOB = Path(__file__).resolve().parents[1] / "jobs" / "dummy-pendulum.yaml"


def job_of_size(n: int):
    """dummy-pendulum's laws, scaled to n contexts."""
    data = yaml.safe_load(JOB.read_text())
    half, q1, q3 = n // 2, n // 4, 3 * n // 4
    g, d = data["contexts"]["features"]
    g["ranges"][0]["ids"], g["ranges"][1]["ids"] = [0, half - 1], [half, n - 1]
    d["ranges"][0]["ids"], d["ranges"][1]["ids"] = [0, q1 - 1], [q1, q3 - 1]
    d["ranges"][2]["ids"] = [q3, n - 1]
    data["contexts"]["n"] = n
    data["contexts"]["groups"] = [
        {"ids": [0, half - 1], "label": "low_g"},
        {"ids": [half, n - 1], "label": "high_g"},
    ]
    return parse_job(data)


def one_run(n: int) -> dict[str, float]:
    job = job_of_size(n)
    contexts = sample_contexts(job.contexts)
    env = make_env(env_config(family="pendulum", contexts=contexts.subset(contexts.ids[:2])))
    spec = module_spec(
        architecture="f1", contexts=contexts, training=job.training, family="pendulum"
    )
    spec.observation_space, spec.action_space = env.observation_space, env.action_space
    module = spec.build()
    cpu0 = time.process_time()
    t0 = time.perf_counter()
    emb = module.context_embeddings(contexts.observed)
    t1 = time.perf_counter()
    part = partition(emb, ClusteringConfig(), min_size=5)
    t2 = time.perf_counter()
    root = NodeRecord("0", None, 0, "ppo", "done", n, members=contexts.ids.tolist())
    state = TreeState(
        nodes={"0": root}, embeddings={"0": NodeEmbeddings(contexts.ids, emb, part.labels)}
    )
    for j in range(part.k):
        ids = contexts.ids[part.labels == j]
        state.nodes[f"0.{j}"] = NodeRecord(
            f"0.{j}", "0", 1, "ppo", n_contexts=len(ids), members=ids.tolist()
        )
    with tempfile.TemporaryDirectory() as tmp:
        store = TreeStore(tmp)
        store.write_contexts(contexts, job.name)
        store.write_tree(state)
        t3 = time.perf_counter()
        back = store.read_tree()
        store.read_contexts()
        t4 = time.perf_counter()
    cpu = time.process_time() - cpu0
    assert back.embeddings["0"].vectors.shape == emb.shape
    return {
        "embed_s": t1 - t0,
        "cluster_s": t2 - t1,
        "write_s": t3 - t2,
        "read_s": t4 - t3,
        "total_s": t4 - t0,
        "cpu_s": cpu,
        "k": part.k,
    }


def main() -> None:
    parser = bench_parser(__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    sizes = [1_000, 10_000] if args.smoke else [1_000, 10_000, 100_000, 1_000_000]
    if args.smoke:
        args.repeats = 1
    runs: dict[int, list[dict[str, float]]] = {n: [] for n in sizes}
    for _ in range(args.repeats):
        for n in sizes:
            runs[n].append(one_run(n))
            r = runs[n][-1]
            print(
                f"N={n:>7}: embed {r['embed_s']:.3f}s cluster {r['cluster_s']:.3f}s "
                f"write {r['write_s']:.3f}s read {r['read_s']:.3f}s total {r['total_s']:.3f}s "
                f"(CPU {r['cpu_s']:.3f}s)"
            )
    table = {
        str(n): {k: round(statistics.median(r[k] for r in rs), 4) for k in rs[0]}
        | {"total_min_s": round(min(r["total_s"] for r in rs), 4)}
        for n, rs in runs.items()
    }
    big = table[str(sizes[-1])]
    passed = big["total_s"] <= 10.0
    path = write_result(
        name="tree_scale",
        metric=f"embed + cluster + write + read of the tree, N = {sizes[-1]:,} contexts (median)",
        value=big["total_s"],
        unit="s",
        target="<= 10 s end to end at N = 1M",
        passed=passed,
        details={"repeats": args.repeats, "by_n": table, "silhouette_sample": 5000},
        smoke=args.smoke,
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
