#!/usr/bin/env bash
# A development CA and the certificates of a ConceptTree stack, made with Debian's openssl.
#
#   scripts/make_certs.sh DIR [--host NAME]... [NAME:ROLE]...
#   scripts/make_certs.sh DIR --revoke NAME...
#   scripts/make_certs.sh DIR --renew-crl
#
# Writes DIR/ca.pem (+ ca.key) and, for every identity, DIR/<name>.pem and DIR/<name>.key.
# A certificate's subject is O=ConceptTree, OU=<role>, CN=<name>: the role the servers check
# (viewer, operator, controller, service; docs/SECURITY.md) and the peer's name (an operator's
# name, a robot id, a service). Every certificate is valid for server and client use and names
# localhost, 127.0.0.1, ::1, its own name and each --host as subject alternative names, so one
# file serves a service behind compose's or Kubernetes' service names.
#
# Default identities: the seven services (the labeler's also for the simulated VLM), "operator",
# "viewer" and the simulated robot "panda-1" (controller). An existing CA in DIR is reused, so
# running the script again adds identities signed by the same CA.
#
# A new CA comes with its revocation list, empty: DIR/crl/<issuer hash>.r0. Services and clients
# given DIR (or the config's crl_dir) check every peer against it.
# --revoke adds each NAME's certificate to DIR/revoked.txt and signs the list again. The new list
# goes to the next free DIR/crl/<hash>.rN (and replaces the older files' contents): a running
# service reads a new suffix at its next handshake (OpenSSL's hashed-directory lookup; it keeps
# the files it has read and uses the newest list), so a revocation needs no restart. A new
# certificate for the same name is made by running the script again with NAME:ROLE after
# removing DIR/NAME.pem. --renew-crl signs the list again without revoking anything (it is
# valid 825 days, as long as the certificates).
#
# Keys are EC P-256, unencrypted, mode 0600: for development and tests. A production CA keeps
# its key offline; the services only need ca.pem and their own certificate and key.
set -euo pipefail

usage() { sed -n '2,17p' "$0" | sed 's/^# \{0,1\}//'; exit 2; }
[[ $# -ge 1 && "$1" != "-h" && "$1" != "--help" ]] || usage
dir=$1
shift
command -v openssl >/dev/null || { echo "make_certs.sh: openssl is not installed (apt-get install openssl)" >&2; exit 1; }

hosts=()
ids=()
revoke=()
renew=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --host) [[ $# -ge 2 ]] || usage; hosts+=("$2"); shift 2 ;;
    --revoke) [[ $# -ge 2 ]] || usage; revoke+=("$2"); shift 2 ;;
    --renew-crl) renew=1; shift ;;
    *:*) ids+=("$1"); shift ;;
    *) echo "make_certs.sh: '$1' is not NAME:ROLE or --host NAME" >&2; exit 2 ;;
  esac
done
# Signs the serials in DIR/revoked.txt (none if it is missing) into the CA's list and writes it
# to every DIR/crl/<hash>.rN and to the next free N.
write_crl() {
  local work hash n i
  work=$(mktemp -d)
  if [[ -f "$dir/revoked.txt" ]]; then
    while read -r serial end when name; do
      printf 'R\t%s\t%s\t%s\tunknown\t/CN=%s\n' "$end" "$when" "$serial" "$name"
    done < "$dir/revoked.txt" > "$work/index.txt"
  else
    : > "$work/index.txt"
  fi
  printf '[ca]\ndefault_ca=dev\n[dev]\ndatabase=%s\ndefault_md=sha256\ndefault_crl_days=825\n' "$work/index.txt" > "$work/ca.cnf"
  mkdir -p "$dir/crl"
  chmod 0755 "$dir/crl"
  hash=$(openssl x509 -in "$dir/ca.pem" -hash -noout)
  n=0
  while [[ -f "$dir/crl/$hash.r$n" ]]; do n=$((n + 1)); done
  # OpenSSL keeps the list with the latest lastUpdate (whole seconds): never two in one second.
  if (( n > 0 )) && [[ $(stat -c %Y "$dir/crl/$hash.r$((n - 1))") -ge $(date +%s) ]]; then sleep 1; fi
  openssl ca -gencrl -config "$work/ca.cnf" -keyfile "$dir/ca.key" -cert "$dir/ca.pem" -out "$work/crl.pem" 2>"$work/err" \
    || { cat "$work/err" >&2; rm -rf "$work"; echo "make_certs.sh: openssl could not write the revocation list" >&2; exit 1; }
  for ((i = 0; i <= n; i++)); do  # write beside, then rename: a reader never sees half a list
    install -m 0644 "$work/crl.pem" "$dir/crl/.$hash.r$i.new"
    mv "$dir/crl/.$hash.r$i.new" "$dir/crl/$hash.r$i"
  done
  rm -rf "$work"
}

if [[ ${#revoke[@]} -gt 0 || $renew == 1 ]]; then
  [[ ${#ids[@]} -eq 0 ]] || { echo "make_certs.sh: --revoke or --renew-crl and NAME:ROLE in one call: run them separately" >&2; exit 2; }
  [[ -f "$dir/ca.pem" && -f "$dir/ca.key" ]] || { echo "make_certs.sh: $dir has no CA (ca.pem, ca.key)" >&2; exit 1; }
  for name in "${revoke[@]+"${revoke[@]}"}"; do
    [[ -f "$dir/$name.pem" ]] || { echo "make_certs.sh: $dir/$name.pem does not exist" >&2; exit 1; }
    serial=$(openssl x509 -in "$dir/$name.pem" -noout -serial | cut -d= -f2)
    grep -q "^$serial " "$dir/revoked.txt" 2>/dev/null && continue
    end=$(date -u -d "$(openssl x509 -in "$dir/$name.pem" -noout -enddate | cut -d= -f2)" +%y%m%d%H%M%SZ)
    echo "$serial $end $(date -u +%y%m%d%H%M%SZ) $name" >> "$dir/revoked.txt"
  done
  write_crl
  listed=0
  [[ -f "$dir/revoked.txt" ]] && listed=$(wc -l < "$dir/revoked.txt")
  echo "revocation list of $dir signed: ${revoke[*]+"${revoke[*]} newly revoked, "}$listed in all; in $dir/crl/, valid 825 days"
  exit 0
fi
if [[ ${#ids[@]} -eq 0 ]]; then
  ids=(store:service concept:service policy:service ingest:service trainer:service gateway:service
       labeler:service operator:operator viewer:viewer panda-1:controller)
fi

mkdir -p "$dir"
umask 077
if [[ ! -f "$dir/ca.pem" || ! -f "$dir/ca.key" ]]; then
  openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -days 3650 \
    -keyout "$dir/ca.key" -out "$dir/ca.pem" -subj "/O=ConceptTree/CN=ConceptTree development CA" \
    -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" 2>/dev/null
fi
[[ -d "$dir/crl" ]] || write_crl  # the empty list: peers are checked from the start

for id in "${ids[@]}"; do
  name=${id%%:*}
  role=${id#*:}
  case "$role" in viewer|operator|controller|service) ;; *)
    echo "make_certs.sh: role '$role' of '$name' is not viewer, operator, controller or service" >&2; exit 2 ;;
  esac
  if [[ ! "$name" =~ ^[A-Za-z0-9._-]{1,64}$ ]]; then
    echo "make_certs.sh: name '$name' must be 1-64 characters of letters, digits and . _ -" >&2; exit 2
  fi
  san="DNS:localhost,DNS:$name,IP:127.0.0.1,IP:::1"
  for h in "${hosts[@]+"${hosts[@]}"}"; do san="$san,DNS:$h"; done
  ext=$(mktemp)
  printf 'basicConstraints=CA:FALSE\nkeyUsage=critical,digitalSignature\nextendedKeyUsage=serverAuth,clientAuth\nsubjectAltName=%s\n' \
    "$san" > "$ext"
  openssl req -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -keyout "$dir/$name.key" \
    -out "$dir/$name.csr" -subj "/O=ConceptTree/OU=$role/CN=$name" 2>/dev/null
  openssl x509 -req -in "$dir/$name.csr" -CA "$dir/ca.pem" -CAkey "$dir/ca.key" -set_serial "0x$(openssl rand -hex 16)" \
    -days 825 -extfile "$ext" -out "$dir/$name.pem" 2>/dev/null
  rm -f "$dir/$name.csr" "$ext"
  chmod 0644 "$dir/$name.pem"
done
chmod 0644 "$dir/ca.pem"
echo "certificates in $dir: ca.pem and ${#ids[@]} identities (${ids[*]})"
