#!/usr/bin/python3
"""History-expanded tree data of realistic size, and scikit-learn's timing on it.

Writes <out>/train.csv (40 feature columns = [c_{t-1}, c_t] of 20 concepts, and
"label" with 11 skills): 4 episodes x 10 skill steps, 50 frames per skill window, rows
= previous window x current window (2,500 per step, 100,000 in all), as the paper
builds them. Then times sklearn 1.2.1 DecisionTreeClassifier(entropy, balanced,
max_depth=7, random_state=0) fit and predict, and writes its export_text to
<out>/sklearn_tree.txt so the C++ benchmark can check it grew the identical tree.
"""
import argparse
import csv
import json
import os
import time

import numpy as np

SKILLS = ["open(fridge)", "move(mango, fridge)", "close(fridge)", "open(microwave)",
          "move(bread, microwave)", "close(microwave)", "set(switch)", "move(bread, plate)",
          "pour(pot, cup)", "move(cola, cup)", "done"]


def generate(seed=0, episodes=4, steps=10, frames=50, m=20):
    rng = np.random.default_rng(seed)
    state_centers = rng.normal(0, 2.5, (len(SKILLS), m))
    rows, labels = [], []
    for e in range(episodes):
        order = [(e + 3 * t) % len(SKILLS) for t in range(steps)]
        windows = []
        for s in order:
            z = state_centers[s] + rng.normal(0, 0.8, m)
            drift = np.linspace(0, 1, frames)[:, None] * rng.normal(0, 1.0, m)
            windows.append((s, 1 / (1 + np.exp(-(z + drift + rng.normal(0, 0.3, (frames, m)))))))
        for t, (s, cur) in enumerate(windows):
            prev = windows[t - 1][1] if t > 0 else cur
            hp = np.repeat(prev, frames, axis=0)
            hc = np.tile(cur, (len(prev), 1))
            rows.append(np.hstack([hp, hc]))
            labels += [SKILLS[s]] * (len(prev) * frames)
    return np.vstack(rows), np.array(labels, dtype=object)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    X, y = generate()
    names = [f"prev_c{j:02d}" for j in range(20)] + [f"c{j:02d}" for j in range(20)]
    with open(os.path.join(a.out, "train.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names + ["label"])
        for r in range(X.shape[0]):
            w.writerow([repr(float(v)) for v in X[r]] + [y[r]])
    from sklearn.tree import DecisionTreeClassifier, export_text
    fit_s, pred_s = [], []
    for _ in range(a.repeats):
        clf = DecisionTreeClassifier(criterion="entropy", class_weight="balanced", max_depth=7, random_state=0)
        t0 = time.perf_counter()
        clf.fit(X, y)
        fit_s.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        clf.predict(X)
        pred_s.append(time.perf_counter() - t0)
    x1 = X[:1]
    t0 = time.perf_counter()
    for _ in range(200):
        clf.predict(x1)
    one = (time.perf_counter() - t0) / 200
    with open(os.path.join(a.out, "sklearn_tree.txt"), "w") as f:
        f.write(export_text(clf, feature_names=names, max_depth=100))
    res = dict(rows=int(X.shape[0]), features=int(X.shape[1]), classes=len(set(y)),
               sklearn_fit_s_min=min(fit_s), sklearn_predict_all_s_min=min(pred_s),
               sklearn_predict_one_s=one, nodes=int(clf.tree_.node_count))
    with open(os.path.join(a.out, "sklearn_timing.json"), "w") as f:
        json.dump(res, f, indent=2)
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
