#!/usr/bin/env python3
"""How whole the crease graph is on each true instance of a synthetic scene.

    python3 scripts/graph_fragmentation.py GRAPH.json TRUTH_PREFIX [--margin F] [--json OUT]

GRAPH.json is `pcl_subsym_features`' graph.json, TRUTH_PREFIX the `pcl_subsym_synth`
truth prefix (PREFIX.json gives each instance's bounding box). An edge belongs to an
instance when at least 80 % of its polyline lies inside the instance's bounding box grown
by F (default 0.08) of the instance's diagonal. Per instance the subgraph of its edges is
summarised by its topology: the number of edges and the sorted degrees of its nodes
(degrees within the subgraph). The most common topology is taken as the reference, and
printed are: edges per instance (median, min, max), the fraction of instances whose
subgraph has the reference topology, and the graph's totals. A fragmented crease graph
shows as many edges per instance and a small fraction.
"""
import argparse
import collections
import json
import statistics
import sys


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("graph")
    ap.add_argument("truth_prefix")
    ap.add_argument("--margin", type=float, default=0.08)
    ap.add_argument("--json", help="write the figures to this file")
    a = ap.parse_args()
    try:
        graph = json.load(open(a.graph))
        truth = json.load(open(a.truth_prefix + ".json"))
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2

    nodes = graph["nodes"]
    edges = graph["edges"]
    per_instance = []
    for inst in truth["instances"]:
        m = a.margin * inst["diagonal"]
        lo = [v - m for v in inst["bbox_min"]]
        hi = [v + m for v in inst["bbox_max"]]

        def inside(p):
            return all(lo[i] <= p[i] <= hi[i] for i in range(3))

        mine = [e for e in edges
                if e["polyline"] and sum(inside(p) for p in e["polyline"]) >= 0.8 * len(e["polyline"])]
        degree = collections.Counter()
        for e in mine:
            degree[e["source"]] += 1
            degree[e["target"]] += 1
        topology = (len(mine), tuple(sorted(degree.values())))
        per_instance.append({"id": inst["id"], "edges": len(mine), "topology": topology,
                             "length": sum(e["length"] for e in mine)})

    counts = collections.Counter(p["topology"] for p in per_instance)
    reference, same = counts.most_common(1)[0] if counts else ((0, ()), 0)
    n_edges = [p["edges"] for p in per_instance]
    out = {
        "instances": len(per_instance),
        "graph_nodes": len(nodes),
        "graph_edges": len(edges),
        "edges_per_instance_median": statistics.median(n_edges) if n_edges else 0,
        "edges_per_instance_min": min(n_edges) if n_edges else 0,
        "edges_per_instance_max": max(n_edges) if n_edges else 0,
        "reference_topology": {"edges": reference[0], "degrees": list(reference[1])},
        "fraction_reference_topology": same / len(per_instance) if per_instance else 0.0,
        "distinct_topologies": len(counts),
    }
    print(f"graph: {out['graph_nodes']} nodes, {out['graph_edges']} edges; "
          f"edges per instance median {out['edges_per_instance_median']} "
          f"[{out['edges_per_instance_min']}, {out['edges_per_instance_max']}]; "
          f"{same}/{len(per_instance)} instances have the reference topology "
          f"({reference[0]} edges, degrees {list(reference[1])}); "
          f"{out['distinct_topologies']} distinct topologies")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
