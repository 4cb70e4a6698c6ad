#!/usr/bin/env python3
"""Predict the next skill for an image and print its decision path, through a running stack.

    PYTHONPATH=build/clients/python /usr/bin/python3 clients/python/examples/predict.py \
        --stack-dir var/ctree --task heat-bread --image frame.png

Addresses: --stack-dir DIR (the stack.json `ctree stack up --data DIR` saved), or
--base-port N [--host H], or --policy ADDR; --tls-dir DIR [--identity operator] for a stack on
mutual TLS (a saved stack.json names its certificates' directory itself).
Exit status: 0 with the decision printed, 1 with one line naming the gRPC status on failure.
"""
import argparse
import sys

from concepttree import Client, ConceptTreeError, StackAddresses


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    where = p.add_mutually_exclusive_group()
    where.add_argument("--stack-dir", help="the --data DIR of `ctree stack up` (reads DIR/stack.json)")
    where.add_argument("--base-port", type=int, help="the --base-port of `ctree stack up`")
    p.add_argument("--host", default="127.0.0.1", help="host with --base-port (default 127.0.0.1)")
    p.add_argument("--policy", help="the policy service's address, overriding the others")
    p.add_argument("--tls-dir", help="certificates of scripts/make_certs.sh DIR (mutual TLS)")
    p.add_argument("--identity", default="operator", help="the certificate to call as (default operator)")
    p.add_argument("--task", required=True, help="task, e.g. heat-bread")
    p.add_argument("--image", required=True, help="PNG or JPEG file, any size (center-cropped to 256x256)")
    p.add_argument("--episode", default="", help="episode whose history c_{t-1} the policy keeps")
    p.add_argument("--dry-run", action="store_true", help="do not store the decision")
    p.add_argument("--deadline", type=float, default=30.0, help="seconds per call (default 30)")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    if args.stack_dir:
        addresses = StackAddresses.from_stack_dir(args.stack_dir)
    elif args.base_port:
        addresses = StackAddresses.from_base_port(args.base_port, args.host)
    else:
        addresses = StackAddresses()
    addresses = addresses.with_overrides(policy=args.policy)
    try:
        with Client(addresses, tls_dir=args.tls_dir, identity=args.identity, deadline_s=args.deadline) as ct:
            d = ct.predict(args.image, task=args.task, episode_id=args.episode, dry_run=args.dry_run)
    except (ConceptTreeError, OSError, ValueError) as e:  # a service's status, or a bad file / address
        print(f"predict.py: {e}", file=sys.stderr)
        return 1
    print(f"skill: {d.skill}")
    stored = "dry run, not stored" if args.dry_run else f"decision {d.decision_id}"
    print(f"{stored}  model {d.model_version}  min margin {d.min_margin:.4f}")
    print("path (concept = value vs threshold):")
    print(d.path_text(), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
