#!/usr/bin/env bash
# Makes a DDS Security keystore for the feeding graph, in the layout of
# `ros2 security create_keystore` / `ros2 security create_enclave` (SROS2), with OpenSSL
# only, so the nodes (ros2-client over RustDDS, security feature) can run with
# ROS_SECURITY_ENABLE=true ROS_SECURITY_KEYSTORE=KEYSTORE_DIR.
#
#   KEYSTORE/public/{ca,identity_ca,permissions_ca}.cert.pem   the CA certificate (copies)
#   KEYSTORE/private/{ca,identity_ca,permissions_ca}.key.pem   its key (copies, unencrypted)
#   KEYSTORE/enclaves/governance.xml, governance.p7s           the signed domain governance
#   KEYSTORE/enclaves/E/{cert.pem,key.pem,identity_ca.cert.pem,permissions_ca.cert.pem,
#                        governance.p7s,permissions.xml,permissions.p7s}   one per enclave E
#
# As SROS2 does: EC prime256v1 keys (PKCS#8 PEM, no password), one self-signed CA serving as
# both identity and permissions CA, enclave certificates with subject CN=<enclave path>,
# XML documents signed as detached S/MIME with `openssl smime -sign -text` (SHA-256).
# Templates: config/security/governance.xml and config/security/permissions.xml.in.
# See config/security/README.md.
set -euo pipefail

readonly SCRIPT_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
readonly TEMPLATE_DIR="${SECURITY_TEMPLATE_DIR:-$SCRIPT_DIR/../config/security}"
readonly OPENSSL="${OPENSSL:-/usr/bin/openssl}"
readonly DEFAULT_CA_NAME="sros2testCA" # SROS2's default CA common name
# Without ENCLAVE arguments: one enclave per node of launch_scripts/graph.yaml (the names
# run_graph.py --keystore gives them) and /feeding/cli for the `feeding` tools.
readonly DEFAULT_ENCLAVES=(/feeding/camera /feeding/detection /feeding/env_classifier /feeding/spanet
    /feeding/action_selector /feeding/arm_control /feeding/debug_image /feeding/web_ui /feeding/cli)
readonly DOMAIN_MIN=0 DOMAIN_MAX=232 # must match governance.xml
# Topics every ros2-client node uses, granted to restricted enclaves unless --no-ros-builtins:
# the Context writes ros_discovery_info and each Node writes rt/parameter_events and (with
# rosout on) rt/rosout; the Spinner reads ros_discovery_info and rt/clock; every node serves
# its parameter services (reads rq/<node>/*_parametersRequest, answers on rr/...Reply).
readonly ROS_BUILTIN_PUBLISH=(ros_discovery_info rt/rosout rt/parameter_events 'rr/*parameter*')
readonly ROS_BUILTIN_SUBSCRIBE=(ros_discovery_info rt/clock 'rq/*parameter*')

usage() {
    cat <<EOF
usage: $(basename "$0") [OPTIONS] KEYSTORE_DIR [ENCLAVE...]

Makes (or adds enclaves to) an SROS2-layout DDS Security keystore. ENCLAVE is an absolute
ROS name like /feeding or /feeding/camera (default: every node of the graph,
${DEFAULT_ENCLAVES[*]}). An existing keystore's
CA is kept; its enclaves named again get fresh permissions (their key and certificate are
kept if still signed by the CA). Options apply to every ENCLAVE of this run: run the script
again on the same keystore for enclaves with other permissions.

Options:
  --ca-name NAME       common name of a NEW keystore's CA (default $DEFAULT_CA_NAME); give a
                       second keystore another name to make an unrelated (rogue) CA
  --force              replace an existing keystore's CA and governance (all enclaves
                       not remade in this run stop validating)
  --valid-days N       validity of certificates and permissions (default 3650)
  --publish PATTERN    restrict: the enclave may publish topics matching PATTERN (repeatable)
  --subscribe PATTERN  restrict: the enclave may subscribe to topics matching PATTERN (repeatable)
  --read-only PATTERN  like --subscribe, and refuses --publish: the enclave publishes
                       only the ros2-client built-in topics (repeatable)
  --no-ros-builtins    with a restriction, do not also grant the topics ros2-client nodes
                       need (publish: ${ROS_BUILTIN_PUBLISH[*]};
                       subscribe: ${ROS_BUILTIN_SUBSCRIBE[*]})
  --permissions FILE   use FILE as permissions.xml (placeholders @SUBJECT_NAME@ @ENCLAVE@
                       @NOT_BEFORE@ @NOT_AFTER@ @DOMAIN_MIN@ @DOMAIN_MAX@ are filled in)
  -h, --help           this text

PATTERN is a DDS topic name glob (RustDDS matches with the glob crate; * also matches /),
e.g. rt/feeding/debug_image or 'rt/feeding/*'; a ROS name starting with / gets the rt
prefix: /feeding/debug_image means rt/feeding/debug_image. Without restriction options the
enclave may publish and subscribe to every topic (*) in domains $DOMAIN_MIN-$DOMAIN_MAX.

Example: $(basename "$0") /tmp/ks /feeding /feeding/camera
         $(basename "$0") --read-only /feeding/debug_image /tmp/ks /viewer
         $(basename "$0") --ca-name rogueCA /tmp/rogue_ks /viewer
EOF
}

die() {
    echo "make_keystore: error: $*" >&2
    exit 1
}

info() {
    echo "make_keystore: $*"
}

# Runs openssl quietly, showing its output only when it fails.
ossl() {
    local out
    if ! out="$("$OPENSSL" "$@" 2>&1)"; then
        echo "$out" >&2
        die "openssl $1 failed"
    fi
}

# An OpenSSL config making a one-CN subject (UTF8String, as SROS2 and RustDDS's subject-name
# parser use), and sections with the extensions SROS2 sets: ext_ca and ext_enclave.
write_openssl_config() {
    local cn="$1" file="$2"
    {
        echo "[req]"
        echo "prompt = no"
        echo "utf8 = yes"
        echo "string_mask = utf8only"
        echo "distinguished_name = dn"
        echo "[dn]"
        echo "CN = $cn"
        echo "[ext_ca]"
        echo "basicConstraints = critical, CA:TRUE, pathlen:1"
        echo "subjectKeyIdentifier = hash"
        echo "authorityKeyIdentifier = keyid:always"
        echo "[ext_enclave]"
        echo "basicConstraints = CA:FALSE"
        echo "subjectKeyIdentifier = hash"
        echo "authorityKeyIdentifier = keyid"
    } >"$file"
}

# An EC prime256v1 private key, PKCS#8 PEM ("BEGIN PRIVATE KEY"), unencrypted, mode 600.
make_key() {
    (umask 077 && ossl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:prime256v1 \
        -pkeyopt ec_param_enc:named_curve -out "$1")
}

# The SHA-256 fingerprint of a certificate's or key's public key, to compare the two.
pubkey_digest() {
    local kind="$1" file="$2"
    if [[ "$kind" == cert ]]; then
        "$OPENSSL" x509 -in "$file" -noout -pubkey 2>/dev/null | "$OPENSSL" pkey -pubin -outform DER 2>/dev/null | sha256sum
    else
        "$OPENSSL" pkey -in "$file" -pubout -outform DER 2>/dev/null | sha256sum
    fi
}

cert_cn() {
    "$OPENSSL" x509 -in "$1" -noout -subject -nameopt sep_multiline,utf8,-esc_msb 2>/dev/null |
        sed -n 's/^ *CN=//p'
}

# Signs an XML document with the CA as SROS2 does: detached multipart/signed S/MIME,
# text mode (content canonicalised to CRLF under a "Content-Type: text/plain" header),
# SHA-256, signed attributes, signer certificate included.
sign_document() {
    local in="$1" out="$2"
    ossl smime -sign -text -md sha256 -in "$in" -out "$out" \
        -signer "$KEYSTORE/public/permissions_ca.cert.pem" \
        -inkey "$KEYSTORE/private/permissions_ca.key.pem"
}

# --- the keystore: CA and governance -------------------------------------------------

make_ca() {
    local tmp="$1"
    info "creating CA '$CA_NAME' in $KEYSTORE"
    mkdir -p "$KEYSTORE/public" "$KEYSTORE/private"
    chmod 700 "$KEYSTORE/private"
    write_openssl_config "$CA_NAME" "$tmp/ca.cnf"
    make_key "$KEYSTORE/private/ca.key.pem"
    ossl req -new -x509 -config "$tmp/ca.cnf" -extensions ext_ca -sha256 \
        -key "$KEYSTORE/private/ca.key.pem" -days "$VALID_DAYS" \
        -set_serial "0x$("$OPENSSL" rand -hex 16)" -out "$KEYSTORE/public/ca.cert.pem"
    local role
    for role in identity_ca permissions_ca; do
        cp -f "$KEYSTORE/public/ca.cert.pem" "$KEYSTORE/public/$role.cert.pem"
        (umask 077 && cp -f "$KEYSTORE/private/ca.key.pem" "$KEYSTORE/private/$role.key.pem")
    done
}

# Checks an existing keystore's CA files belong together; fails with advice otherwise.
check_existing_ca() {
    local f
    for f in public/ca.cert.pem public/identity_ca.cert.pem public/permissions_ca.cert.pem \
        private/ca.key.pem private/identity_ca.key.pem private/permissions_ca.key.pem; do
        [[ -f "$KEYSTORE/$f" ]] || die "$KEYSTORE is an incomplete keystore: $f is missing (use --force to make a new CA)"
    done
    [[ "$(pubkey_digest cert "$KEYSTORE/public/permissions_ca.cert.pem")" == \
        "$(pubkey_digest key "$KEYSTORE/private/permissions_ca.key.pem")" ]] ||
        die "$KEYSTORE: private/permissions_ca.key.pem does not match public/permissions_ca.cert.pem"
    [[ "$(pubkey_digest cert "$KEYSTORE/public/identity_ca.cert.pem")" == \
        "$(pubkey_digest key "$KEYSTORE/private/identity_ca.key.pem")" ]] ||
        die "$KEYSTORE: private/identity_ca.key.pem does not match public/identity_ca.cert.pem"
    cmp -s "$KEYSTORE/public/identity_ca.cert.pem" "$KEYSTORE/public/permissions_ca.cert.pem" ||
        die "$KEYSTORE has separate identity and permissions CAs; this script supports one CA only"
    local existing
    existing="$(cert_cn "$KEYSTORE/public/ca.cert.pem")"
    if [[ -n "$CA_NAME_GIVEN" && "$existing" != "$CA_NAME" ]]; then
        die "$KEYSTORE already has CA '$existing', not '$CA_NAME' (use --force to replace it, or another KEYSTORE_DIR)"
    fi
    info "using the existing CA '$existing' of $KEYSTORE"
}

make_governance() {
    local src="$TEMPLATE_DIR/governance.xml"
    [[ -f "$src" ]] || die "governance template $src not found (set SECURITY_TEMPLATE_DIR)"
    mkdir -p "$KEYSTORE/enclaves"
    cp -f "$src" "$KEYSTORE/enclaves/governance.xml"
    sign_document "$KEYSTORE/enclaves/governance.xml" "$KEYSTORE/enclaves/governance.p7s"
    info "signed $KEYSTORE/enclaves/governance.p7s"
}

# --- enclaves ------------------------------------------------------------------------

# The directory of an enclave: enclaves/ for "/", enclaves/a/b for "/a/b".
enclave_dir() {
    if [[ "$1" == / ]]; then echo "$KEYSTORE/enclaves"; else echo "$KEYSTORE/enclaves$1"; fi
}

# Key and certificate: kept if the certificate is still the CA's and names the enclave.
make_identity() {
    local enclave="$1" dir="$2" tmp="$3"
    local cert="$dir/cert.pem" key="$dir/key.pem"
    if [[ -f "$cert" && -f "$key" ]] &&
        "$OPENSSL" verify -CAfile "$KEYSTORE/public/identity_ca.cert.pem" "$cert" >/dev/null 2>&1 &&
        [[ "$(cert_cn "$cert")" == "$enclave" ]] &&
        [[ "$(pubkey_digest cert "$cert")" == "$(pubkey_digest key "$key")" ]]; then
        info "enclave $enclave: keeping its key and certificate"
        return
    fi
    info "enclave $enclave: creating key and certificate CN=$enclave"
    write_openssl_config "$enclave" "$tmp/enclave.cnf"
    make_key "$key"
    ossl req -new -config "$tmp/enclave.cnf" -key "$key" -out "$tmp/enclave.csr"
    ossl x509 -req -in "$tmp/enclave.csr" -sha256 -days "$VALID_DAYS" \
        -CA "$KEYSTORE/public/identity_ca.cert.pem" -CAkey "$KEYSTORE/private/identity_ca.key.pem" \
        -set_serial "0x$("$OPENSSL" rand -hex 16)" \
        -extfile "$tmp/enclave.cnf" -extensions ext_enclave -out "$cert"
}

# <publish>/<subscribe> element with one <topic> per argument; nothing if no topics.
criteria_xml() {
    local element="$1"
    shift
    (($# > 0)) || return 0
    printf '                <%s>\n                    <topics>\n' "$element"
    local t
    for t in "$@"; do printf '                        <topic>%s</topic>\n' "$t"; done
    printf '                    </topics>\n                </%s>' "$element"
}

# Fills the placeholders of a permissions template: $1 template file, $2 enclave.
fill_permissions() {
    local text enclave="$2"
    text="$(<"$1")"
    text="${text//@ENCLAVE@/$enclave}"
    text="${text//@SUBJECT_NAME@/CN=$enclave}"
    text="${text//@NOT_BEFORE@/$NOT_BEFORE}"
    text="${text//@NOT_AFTER@/$NOT_AFTER}"
    text="${text//@DOMAIN_MIN@/$DOMAIN_MIN}"
    text="${text//@DOMAIN_MAX@/$DOMAIN_MAX}"
    text="${text//@PUBLISH@/$PUBLISH_XML}"
    text="${text//@SUBSCRIBE@/$SUBSCRIBE_XML}"
    printf '%s\n' "$text"
}

make_permissions() {
    local enclave="$1" dir="$2"
    if [[ -n "$PERMISSIONS_FILE" ]]; then
        fill_permissions "$PERMISSIONS_FILE" "$enclave" >"$dir/permissions.xml"
        grep -q "<subject_name>CN=$enclave</subject_name>" "$dir/permissions.xml" ||
            info "warning: $PERMISSIONS_FILE has no <subject_name>CN=$enclave</subject_name>: RustDDS will find no grant for $enclave"
    else
        fill_permissions "$TEMPLATE_DIR/permissions.xml.in" "$enclave" >"$dir/permissions.xml"
    fi
    sign_document "$dir/permissions.xml" "$dir/permissions.p7s"
}

make_enclave() {
    local enclave="$1" tmp="$2" dir
    dir="$(enclave_dir "$enclave")"
    mkdir -p "$dir"
    make_identity "$enclave" "$dir" "$tmp"
    cp -f "$KEYSTORE/public/identity_ca.cert.pem" "$dir/identity_ca.cert.pem"
    cp -f "$KEYSTORE/public/permissions_ca.cert.pem" "$dir/permissions_ca.cert.pem"
    [[ "$dir" == "$KEYSTORE/enclaves" ]] || cp -f "$KEYSTORE/enclaves/governance.p7s" "$dir/governance.p7s"
    make_permissions "$enclave" "$dir"
    info "enclave $enclave: $dir ($POLICY_DESC)"
}

# Lists enclave directories whose certificate the current CA did not sign.
warn_stale_enclaves() {
    local cert
    while IFS= read -r -d '' cert; do
        "$OPENSSL" verify -CAfile "$KEYSTORE/public/identity_ca.cert.pem" "$cert" >/dev/null 2>&1 ||
            info "warning: $(dirname "$cert") was made with another CA; remake it or delete it"
    done < <(find "$KEYSTORE/enclaves" -name cert.pem -print0 2>/dev/null)
}

# --- arguments -----------------------------------------------------------------------

# A topic pattern as a DDS topic name: /a/b -> rt/a/b; others as given.
dds_topic() {
    local p="$1"
    [[ -n "$p" ]] || die "empty topic pattern"
    [[ "$p" != *[\<\>\&\"\'[:space:]]* ]] || die "topic pattern '$p' has characters not allowed in a topic name"
    if [[ "$p" == /* ]]; then echo "rt$p"; else echo "$p"; fi
}

check_enclave_name() {
    [[ "$1" == / || "$1" =~ ^(/[A-Za-z_][A-Za-z0-9_]*)+$ ]] ||
        die "enclave '$1' is not an absolute ROS name like /feeding or /feeding/camera"
}

main() {
    CA_NAME="$DEFAULT_CA_NAME"
    CA_NAME_GIVEN=""
    local force="" restricted="" read_only="" builtins=1
    VALID_DAYS=3650
    PERMISSIONS_FILE=""
    local publish=() subscribe=() positional=()
    while (($# > 0)); do
        case "$1" in
        -h | --help) usage; exit 0 ;;
        --ca-name) (($# >= 2)) || die "--ca-name needs a NAME"; CA_NAME="$2"; CA_NAME_GIVEN=1; shift ;;
        --force) force=1 ;;
        --valid-days) (($# >= 2)) || die "--valid-days needs N"; VALID_DAYS="$2"; shift ;;
        --publish) (($# >= 2)) || die "--publish needs a PATTERN"; publish+=("$(dds_topic "$2")"); restricted=1; shift ;;
        --subscribe) (($# >= 2)) || die "--subscribe needs a PATTERN"; subscribe+=("$(dds_topic "$2")"); restricted=1; shift ;;
        --read-only) (($# >= 2)) || die "--read-only needs a PATTERN"; subscribe+=("$(dds_topic "$2")"); restricted=1; read_only=1; shift ;;
        --no-ros-builtins) builtins="" ;;
        --permissions) (($# >= 2)) || die "--permissions needs a FILE"; PERMISSIONS_FILE="$2"; shift ;;
        --) shift; positional+=("$@"); break ;;
        -*) usage >&2; die "unknown option $1" ;;
        *) positional+=("$1") ;;
        esac
        shift
    done

    (("${#positional[@]}" >= 1)) || { usage >&2; die "KEYSTORE_DIR missing"; }
    [[ -x "$OPENSSL" ]] || die "$OPENSSL not found"
    [[ "$CA_NAME" =~ ^[A-Za-z0-9][A-Za-z0-9\ _.-]*$ ]] || die "--ca-name '$CA_NAME': use letters, digits, space, _ . -"
    [[ "$VALID_DAYS" =~ ^[1-9][0-9]*$ ]] || die "--valid-days '$VALID_DAYS' is not a positive number"
    [[ -z "$read_only" || "${#publish[@]}" -eq 0 ]] || die "--read-only and --publish exclude each other"
    [[ -z "$PERMISSIONS_FILE" || -z "$restricted" ]] || die "--permissions excludes --publish/--subscribe/--read-only"
    [[ -z "$PERMISSIONS_FILE" || -f "$PERMISSIONS_FILE" ]] || die "permissions file $PERMISSIONS_FILE not found"
    [[ -f "$TEMPLATE_DIR/permissions.xml.in" ]] || die "permissions template $TEMPLATE_DIR/permissions.xml.in not found (set SECURITY_TEMPLATE_DIR)"

    mkdir -p "${positional[0]}"
    KEYSTORE="$(cd "${positional[0]}" && pwd)"
    local enclaves=("${positional[@]:1}")
    ((${#enclaves[@]} > 0)) || enclaves=("${DEFAULT_ENCLAVES[@]}")
    local e
    for e in "${enclaves[@]}"; do check_enclave_name "$e"; done

    # The permissions: all topics, or the given ones plus ros2-client's built-in topics.
    if [[ -n "$restricted" ]]; then
        if [[ -n "$builtins" ]]; then
            publish=("${ROS_BUILTIN_PUBLISH[@]}" "${publish[@]}")
            subscribe=("${ROS_BUILTIN_SUBSCRIBE[@]}" "${subscribe[@]}")
        fi
        ((${#publish[@]} + ${#subscribe[@]} > 0)) || die "the restriction grants no topic at all"
        POLICY_DESC="publish: ${publish[*]:-nothing}; subscribe: ${subscribe[*]:-nothing}"
    elif [[ -n "$PERMISSIONS_FILE" ]]; then
        POLICY_DESC="permissions from $PERMISSIONS_FILE"
    else
        publish=("*")
        subscribe=("*")
        POLICY_DESC="publish and subscribe: all topics"
    fi
    PUBLISH_XML="$(criteria_xml publish ${publish[@]+"${publish[@]}"})"
    SUBSCRIBE_XML="$(criteria_xml subscribe ${subscribe[@]+"${subscribe[@]}"})"
    # Validity as RustDDS parses it (YYYY-MM-DDTHH:MM:SS, UTC): from a day ago, as SROS2.
    NOT_BEFORE="$(date -u -d '1 day ago' +%Y-%m-%dT%H:%M:%S)"
    NOT_AFTER="$(date -u -d "+$VALID_DAYS days" +%Y-%m-%dT%H:%M:%S)"

    local tmp
    tmp="$(mktemp -d)"
    TMP_DIR="$tmp"
    trap 'rm -rf "$TMP_DIR"' EXIT

    if [[ -n "$force" ]]; then
        rm -f "$KEYSTORE"/public/{ca,identity_ca,permissions_ca}.cert.pem \
            "$KEYSTORE"/private/{ca,identity_ca,permissions_ca}.key.pem \
            "$KEYSTORE"/enclaves/governance.{xml,p7s}
    fi
    if [[ -e "$KEYSTORE/public/ca.cert.pem" || -e "$KEYSTORE/private/ca.key.pem" ||
        -e "$KEYSTORE/public/permissions_ca.cert.pem" || -e "$KEYSTORE/private/permissions_ca.key.pem" ]]; then
        check_existing_ca
    else
        make_ca "$tmp"
    fi
    if [[ -n "$force" || ! -f "$KEYSTORE/enclaves/governance.p7s" ]]; then
        make_governance
    fi

    for e in "${enclaves[@]}"; do make_enclave "$e" "$tmp"; done
    [[ -z "$force" ]] || warn_stale_enclaves
    info "done: ROS_SECURITY_KEYSTORE=$KEYSTORE"
}

main "$@"
