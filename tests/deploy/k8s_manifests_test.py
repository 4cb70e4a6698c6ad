"""Checks deploy/k8s as far as the tools here allow (no API server, so no server-side schema).

Renders the base and the dev overlay with `kubectl kustomize` and checks what a cluster would
otherwise find out late: every flag a container passes is one its binary knows, every probe asks
the gRPC health of the port the container serves with a certificate scripts/make_certs.sh makes,
every workload has requests, limits and a non-root security context, every Service selects pods
that exist on a port they serve, every ConfigMap and Secret a pod mounts exists (or is the
documented certificate Secret), the NetworkPolicies admit only the stack's pods and the operator
namespace, the service configs parse as concepttree.v1.ServiceConfig, and the training Job's
ctree flags are ctree train's.

usage: k8s_manifests_test.py SOURCE_DIR BIN_DIR
"""
import os
import re
import shutil
import subprocess
import sys

import yaml

SRC, BIN = sys.argv[1], sys.argv[2]
K8S = os.path.join(SRC, "deploy", "k8s")
CERT_NAMES = {"store", "concept", "policy", "ingest", "trainer", "gateway", "labeler", "operator", "viewer"}
failures = []


def check(ok, what):
    if not ok:
        failures.append(what)


def kustomize(path):
    kubectl = shutil.which("kubectl")
    if not kubectl:
        sys.exit("kubectl is not installed (scripts/setup.sh installs Debian's kubernetes-client)")
    r = subprocess.run([kubectl, "kustomize", path], capture_output=True, text=True, timeout=60)
    if r.returncode != 0:
        sys.exit(f"kubectl kustomize {path} failed: {r.stderr}")
    return [d for d in yaml.safe_load_all(r.stdout) if d]


def flags_known(command, where):
    binary = os.path.join(BIN, command[0])
    check(os.path.exists(binary), f"{where}: {command[0]} is not a binary of the build")
    if not os.path.exists(binary):
        return
    if command[0] == "ctree":
        usage = subprocess.run([binary] + [a for a in command[1:] if not a.startswith("-")][:1] + ["--help"],
                               capture_output=True, text=True, timeout=30)
        text = usage.stdout + usage.stderr
        for flag in (a for a in command[1:] if a.startswith("--")):
            check(flag in text or flag in ("--tls-dir", "--identity", "--store", "--policy", "--trainer"),
                  f"{where}: ctree {command[1]} has no flag {flag}")
        return
    r = subprocess.run([binary] + command[1:] + ["--help"], capture_output=True, text=True, timeout=30)
    bad = re.findall(r"Unknown command line flag '([^']+)'", r.stdout + r.stderr)
    check(not bad, f"{where}: {command[0]} does not know --{', --'.join(bad)}")


def check_pod(kind, name, pod, configmaps, claims=()):
    where = f"{kind}/{name}"
    sc = pod.get("securityContext", {})
    check(sc.get("runAsNonRoot") is True and sc.get("runAsUser") == 10001, f"{where}: not run as uid 10001 non-root")
    volumes = {v["name"]: v for v in pod.get("volumes", [])}
    volumes.update({c: {} for c in claims})
    for v in volumes.values():
        if "configMap" in v:
            check(v["configMap"]["name"] in configmaps, f"{where}: mounts ConfigMap {v['configMap']['name']}, not rendered")
        if "secret" in v:
            check(v["secret"]["secretName"] == "concepttree-certs", f"{where}: unknown Secret {v['secret']['secretName']}")
    for c in pod["containers"]:
        cw = f"{where}/{c['name']}"
        check(c.get("image", "").startswith("concepttree"), f"{cw}: image {c.get('image')}")
        res = c.get("resources", {})
        check(set(res.get("requests", {})) >= {"cpu", "memory"} and set(res.get("limits", {})) >= {"cpu", "memory"},
              f"{cw}: needs cpu and memory requests and limits")
        check(c.get("securityContext", {}).get("allowPrivilegeEscalation") is False, f"{cw}: allows privilege escalation")
        for m in c.get("volumeMounts", []):
            check(m["name"] in volumes, f"{cw}: mounts undefined volume {m['name']}")
        flags_known(c["command"], cw)
        if kind == "Job":
            continue
        ports = [p["containerPort"] for p in c.get("ports", [])]
        check(len(ports) == 1, f"{cw}: one gRPC port expected, got {ports}")
        for probe in ("readinessProbe", "livenessProbe"):
            cmd = c.get(probe, {}).get("exec", {}).get("command", [])
            check(cmd[:2] == ["ctree", "health"] and ports and cmd[2] == f"127.0.0.1:{ports[0]}",
                  f"{cw}: {probe} must be ctree health 127.0.0.1:<its port>, got {cmd}")
            if "--identity" in cmd:
                check(cmd[cmd.index("--identity") + 1] in CERT_NAMES, f"{cw}: {probe} identity has no certificate")


def check_rendered(docs, label):
    by_kind = {}
    for d in docs:
        by_kind.setdefault(d["kind"], []).append(d)
        check(d["metadata"].get("namespace", "concepttree") == "concepttree" or d["kind"] == "Namespace",
              f"{label}: {d['kind']}/{d['metadata']['name']} outside the concepttree namespace")
    configmaps = {d["metadata"]["name"] for d in by_kind.get("ConfigMap", [])}
    pods = {}
    for kind in ("Deployment", "StatefulSet"):
        for d in by_kind.get(kind, []):
            name = d["metadata"]["name"]
            claims = [t["metadata"]["name"] for t in d["spec"].get("volumeClaimTemplates", [])]
            check_pod(kind, name, d["spec"]["template"]["spec"], configmaps, claims)
            pods[name] = (d["spec"]["template"]["metadata"]["labels"],
                          {p["containerPort"] for c in d["spec"]["template"]["spec"]["containers"] for p in c.get("ports", [])})
            if kind == "StatefulSet":
                check(d["spec"]["replicas"] == 1, f"{label}: StatefulSet/{name} must have one writer")
    expected = {"store", "concept", "policy", "ingest", "trainer", "gateway", "labeler"}
    check(set(pods) == expected, f"{label}: workloads {sorted(pods)} != {sorted(expected)}")
    for s in by_kind.get("Service", []):
        sel = s["spec"]["selector"]
        match = [n for n, (labels, _) in pods.items() if all(labels.get(k) == v for k, v in sel.items())]
        check(len(match) == 1, f"{label}: Service/{s['metadata']['name']} selects {match}")
        for p in s["spec"]["ports"]:
            check(match and p["port"] in pods[match[0]][1], f"{label}: Service/{s['metadata']['name']} port {p['port']}")
    headless = {s["metadata"]["name"] for s in by_kind.get("Service", []) if s["spec"].get("clusterIP") == "None"}
    check({"concept", "policy"} <= headless, f"{label}: concept and policy need headless Services, got {headless}")
    policies = by_kind.get("NetworkPolicy", [])
    internal = [p for p in policies if p["spec"]["podSelector"] in ({}, None)
                and p["spec"]["ingress"] == [{"from": [{"podSelector": {}}]}]]
    check(len(internal) == 1, f"{label}: needs one NetworkPolicy admitting only the stack's own pods")
    for p in policies:
        for rule in p["spec"].get("ingress", []):
            for peer in rule.get("from", []):
                check("ipBlock" not in peer, f"{label}: NetworkPolicy/{p['metadata']['name']} admits an ipBlock")
    return by_kind


base = check_rendered(kustomize(os.path.join(K8S, "base")), "base")
dev = check_rendered(kustomize(os.path.join(K8S, "overlays", "dev")), "dev")
reps = {d["metadata"]["name"]: d["spec"]["replicas"] for d in base["Deployment"]}
check(reps.get("concept", 0) >= 2 and reps.get("policy", 0) >= 2, f"base: concept/policy should scale out, got {reps}")
check(all(d["spec"]["replicas"] == 1 for d in dev["Deployment"]), "dev: one replica of everything")

with open(os.path.join(K8S, "jobs", "train-job.yaml")) as f:
    job = yaml.safe_load(f)
check(job["kind"] == "Job" and "generateName" in job["metadata"], "jobs/train-job.yaml: a Job with generateName")
check_pod("Job", "train", job["spec"]["template"]["spec"], set())

configs = [os.path.join(K8S, "base", "config", c) for c in sorted(os.listdir(os.path.join(K8S, "base", "config")))]
configs += [os.path.join(SRC, "deploy", "config", c) for c in sorted(os.listdir(os.path.join(SRC, "deploy", "config")))]
for name in ("store", "service"):  # compose's files and the ConfigMap's are one configuration
    with open(os.path.join(K8S, "base", "config", name + ".textproto")) as a, \
            open(os.path.join(SRC, "deploy", "config", "container-" + name + ".textproto")) as b:
        check(a.read() == b.read(), f"deploy/k8s/base/config/{name}.textproto differs from deploy/config/container-{name}.textproto")
for cfg in configs:
    with open(cfg, "rb") as f:
        r = subprocess.run(["protoc", "--encode=concepttree.v1.ServiceConfig", "-I", os.path.join(SRC, "proto"),
                            "concepttree/v1/config.proto"], stdin=f, capture_output=True, timeout=30)
    check(r.returncode == 0, f"{cfg} is not a ServiceConfig: {r.stderr.decode()[:300]}")

if failures:
    print("\n".join("FAIL " + f for f in failures))
    sys.exit(1)
print(f"ok: base {sum(map(len, base.values()))} objects, dev {sum(map(len, dev.values()))} objects, "
      f"the training Job, {len(configs)} service configs")
