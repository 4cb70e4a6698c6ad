#!/usr/bin/python3
"""Generates tree-parity cases with scikit-learn (Debian's python3-sklearn 1.2.1).

For each case it writes <out>/case_<i>.csv (feature columns + "label"), and
<out>/case_<i>.json with the fit parameters and sklearn's fitted tree: node arrays
(thresholds as float.hex for bit-exact comparison), predictions, probabilities and
leaf ids on a held-out test matrix (<out>/case_<i>_test.csv), and export_text.
Run with /usr/bin/python3; `--count` prints the number of cases.
"""
import argparse
import json
import os
import sys

import numpy as np

NUM_CASES = 28


def concept_like(rng, n, m, k):
    """Sigmoid-squashed class-dependent values in (0, 1), like learned concepts."""
    y = rng.integers(0, k, n)
    centers = rng.normal(0, 2.5, (k, m))
    z = centers[y] + rng.normal(0, 1.0, (n, m))
    return 1 / (1 + np.exp(-z)), y


def history_expanded(rng, steps, frames, m, k):
    """The paper's history rows: previous window x current window (Cartesian)."""
    windows = []
    for t in range(steps):
        label = t % k
        base = rng.normal(0, 2.0, m) + (label - k / 2)
        z = base + rng.normal(0, 0.4, (frames, m))
        windows.append((label, 1 / (1 + np.exp(-z))))
    rows, ys = [], []
    for t, (label, cur) in enumerate(windows):
        prev = windows[t - 1][1] if t > 0 else cur
        for hp in prev:
            for hc in cur:
                rows.append(np.concatenate([hp, hc]))
                ys.append(label)
    return np.array(rows), np.array(ys)


SKILLS = ["open(fridge)", "move(mango, fridge)", "close(fridge)", "move(banana, plate)",
          "set(switch)", "pour(pot, cup)", 'say("hi", "there")', "move(bread, microwave)",
          "open(microwave)", "close(microwave)", "move(cheezit, cabinet)", "open(cabinet)",
          "move(cola, cup)", "insert(straw, cup)", "move(kettle, funnel)", "done"]


def make_case(i):
    rng = np.random.default_rng(1000 + i)
    crit = ["entropy", "gini"][i % 2]
    cw = ["balanced", None][(i // 2) % 2]
    depth = [7, None, 3, 1, 5, 12, 4][i % 7]
    seed = [0, 1, 42, 12345, 3, 17, 7][(i // 3) % 7]
    kind = i % 14
    if kind == 0:    # continuous blobs
        n, m, k = 400, 6, 3
        y = rng.integers(0, k, n)
        X = rng.normal(0, 1, (n, m)) + y[:, None] * rng.normal(0, 1, m)
    elif kind == 1:  # heavily tied: one decimal
        n, m, k = 500, 8, 4
        X, y = concept_like(rng, n, m, k)
        X = np.round(X, 1)
    elif kind == 2:  # duplicated columns
        n, m, k = 300, 5, 3
        X, y = concept_like(rng, n, m, k)
        X = np.hstack([X, X[:, [0, 2]], X[:, [0]]])
    elif kind == 3:  # constant columns mixed in
        n, m, k = 300, 6, 4
        X, y = concept_like(rng, n, m, k)
        X[:, 1] = 0.5
        X[:, 4] = 0.0
        X = np.hstack([X, np.full((n, 2), 0.25)])
    elif kind == 4:  # one class
        n, m, k = 120, 4, 1
        X = rng.random((n, m))
        y = np.zeros(n, dtype=int)
    elif kind == 5:  # many classes
        n, m, k = 900, 10, 15
        X, y = concept_like(rng, n, m, k)
    elif kind == 6:  # binary features, extreme ties
        n, m, k = 400, 12, 5
        X = (rng.random((n, m)) < 0.5).astype(float)
        y = (X[:, 0] * 2 + X[:, 3] + (rng.random(n) < 0.2)).astype(int) % k
    elif kind == 7:  # history-expanded rows, Cartesian products
        X, y = history_expanded(rng, steps=6, frames=12, m=5, k=4)
        k = 4
    elif kind == 8:  # values within 1e-7 of each other (FEATURE_THRESHOLD)
        n, m, k = 300, 4, 3
        y = rng.integers(0, k, n)
        X = 0.5 + (y[:, None] + rng.integers(0, 3, (n, m))) * 4e-8
        X[:, 3] = rng.random(n)
    elif kind == 9:  # larger continuous
        n, m, k = 2500, 20, 6
        X, y = concept_like(rng, n, m, k)
    elif kind == 10:  # imbalanced classes, few distinct values
        n, m, k = 600, 6, 4
        y = np.minimum(rng.geometric(0.5, n) - 1, k - 1)
        X = rng.integers(0, 4, (n, m)) / 3.0 + y[:, None] * 0.1 * (rng.random((n, m)) < 0.5)
    elif kind == 11:  # large magnitudes and negatives (threshold midpoint rounding)
        n, m, k = 300, 5, 3
        y = rng.integers(0, k, n)
        X = rng.normal(0, 1e6, (n, m)) + y[:, None] * 3e5
        X[:, 0] = np.float32(16777216.0) + rng.integers(0, 3, n)
    elif kind == 12:  # exact duplicate rows with conflicting labels
        n, m, k = 200, 3, 3
        base = rng.random((40, m))
        X = base[rng.integers(0, 40, n)]
        y = rng.integers(0, k, n)
    else:            # two classes, many features
        n, m, k = 800, 30, 2
        X, y = concept_like(rng, n, m, k)
    names = SKILLS if i % 4 != 3 else [f"skill_{c:02d}" for c in range(16)]
    labels = np.array([names[c] for c in y], dtype=object)
    features = [f"c{j}_{'obj'}_{'open' if j % 2 else 'inside'}" for j in range(X.shape[1])]
    Xtest = X[rng.permutation(X.shape[0])[: min(200, X.shape[0])]].copy()
    Xtest = Xtest + rng.normal(0, 0.05, Xtest.shape) * (np.abs(Xtest).mean() + 1e-9)
    return dict(X=X, labels=labels, features=features, Xtest=Xtest,
                params=dict(criterion=crit, class_weight=cw, max_depth=depth, random_state=seed))


def write_csv(path, X, features, labels=None):
    import csv
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(features + (["label"] if labels is not None else []))
        for r in range(X.shape[0]):
            row = [repr(float(v)) for v in X[r]]
            if labels is not None:
                row.append(labels[r])
            w.writerow(row)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out")
    ap.add_argument("--count", action="store_true")
    a = ap.parse_args()
    if a.count:
        print(NUM_CASES)
        return
    from sklearn.tree import DecisionTreeClassifier, export_text
    os.makedirs(a.out, exist_ok=True)
    for i in range(NUM_CASES):
        c = make_case(i)
        clf = DecisionTreeClassifier(**c["params"]).fit(c["X"], c["labels"])
        t = clf.tree_
        write_csv(os.path.join(a.out, f"case_{i}.csv"), c["X"], c["features"], c["labels"])
        write_csv(os.path.join(a.out, f"case_{i}_test.csv"), c["Xtest"], c["features"])
        doc = dict(
            params=c["params"],
            classes=[str(x) for x in clf.classes_],
            children_left=t.children_left.tolist(),
            children_right=t.children_right.tolist(),
            feature=t.feature.tolist(),
            threshold=[float(v).hex() for v in t.threshold],
            impurity=[float(v).hex() for v in t.impurity],
            n_node_samples=t.n_node_samples.tolist(),
            weighted_n_node_samples=[float(v).hex() for v in t.weighted_n_node_samples],
            value=[[float(v).hex() for v in row] for row in t.value[:, 0, :]],
            predict=[str(x) for x in clf.predict(c["Xtest"])],
            proba=[[float(v).hex() for v in row] for row in clf.predict_proba(c["Xtest"])],
            apply=clf.apply(c["Xtest"]).tolist(),
            export_text=export_text(clf, feature_names=c["features"]),
            export_text_weights=export_text(clf, feature_names=c["features"], show_weights=True,
                                            max_depth=3, decimals=4),
        )
        with open(os.path.join(a.out, f"case_{i}.json"), "w") as f:
            json.dump(doc, f)
    print(f"wrote {NUM_CASES} cases to {a.out}")


if __name__ == "__main__":
    sys.exit(main())
