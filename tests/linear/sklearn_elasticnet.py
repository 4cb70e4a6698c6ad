"""Reference fit for tests/linear/sklearn_compare_test.cc.

usage: sklearn_elasticnet.py X_std.csv y.csv lambda alpha out.json

Fits sklearn's LogisticRegression(penalty='elasticnet', solver='saga',
multi_class='multinomial') on already standardised X. sklearn minimises
  C * sum_i CE_i + l1_ratio * |W|_1 + (1 - l1_ratio)/2 * |W|^2  (intercept free),
which divided by C*n is our mean objective
  (1/n) sum_i CE_i + lam*alpha*|W|_1 + lam*(1-alpha)/2 * |W|^2
with C = 1/(n*lam) and l1_ratio = alpha. Both values are written so the test
can check the mapping numerically.
"""
import json
import sys

try:
    import numpy as np
    from sklearn.linear_model import LogisticRegression
    import sklearn
except ImportError as e:  # the test turns this into a clear failure
    sys.stderr.write(f"python3-sklearn / python3-numpy missing ({e}); "
                     "install them with scripts/setup.sh (apt: python3-sklearn)\n")
    sys.exit(3)


def main():
    x_path, y_path, lam, alpha, out_path = sys.argv[1:6]
    lam = float(lam)
    alpha = float(alpha)
    X = np.loadtxt(x_path, delimiter=",", ndmin=2)
    y = np.loadtxt(y_path, dtype=int, ndmin=1)
    n = X.shape[0]
    C = 1.0 / (n * lam)
    clf = LogisticRegression(penalty="elasticnet", solver="saga", l1_ratio=alpha, C=C,
                             multi_class="multinomial", tol=1e-10, max_iter=200000,
                             random_state=0)
    clf.fit(X, y)
    W = clf.coef_
    b = clf.intercept_
    logits = X @ W.T + b
    m = logits.max(axis=1, keepdims=True)
    lse = (m[:, 0] + np.log(np.exp(logits - m).sum(axis=1)))
    ce = lse - logits[np.arange(n), y]
    l1 = np.abs(W).sum()
    l2 = (W ** 2).sum()
    ours = ce.mean() + lam * alpha * l1 + 0.5 * lam * (1 - alpha) * l2
    theirs = C * ce.sum() + alpha * l1 + 0.5 * (1 - alpha) * l2
    out = {
        "sklearn_version": sklearn.__version__,
        "C": C,
        "n_iter": int(np.max(clf.n_iter_)),
        "coef": W.tolist(),
        "intercept": b.tolist(),
        "accuracy": float((clf.predict(X) == y).mean()),
        "objective_mean_form": float(ours),
        "objective_sklearn_form_over_Cn": float(theirs / (C * n)),
        "nnz_exact": int((W != 0).sum()),
        "nnz_1e-5": int((np.abs(W) > 1e-5).sum()),
    }
    with open(out_path, "w") as f:
        json.dump(out, f)


if __name__ == "__main__":
    main()
