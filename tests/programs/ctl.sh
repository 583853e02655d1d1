#!/usr/bin/env bash
# seamtrack ctl (docs/control.md): the exit codes (0 "ok": true, 1 "ok": false or a reply that is
# not JSON, 2 bad usage or an invalid config, 4 no daemon reachable), the reply on stdout,
# against a fake daemon (python) on a Unix socket in $work.
set -u
bin=$1; src=$2
. "$src/tests/programs/lib.bash"
st="$bin/seamtrack"

# No daemon: exit 4, the reason on stderr, nothing on stdout.
expect_exit 4 "no daemon" "$st" ctl --socket /nonexistent/x.sock status
expect_line "$err" "^seamtrack ctl: cannot connect to /nonexistent/x.sock: No such file or directory" "no daemon named"
[ -s "$out" ] && fail "no daemon: something on stdout"

# Bad usage: exit 2, naming what is allowed.
expect_exit 2 "bad command word" "$st" ctl --socket "$work/x.sock" launch
expect_line "$err" "launch" "bad command word named"
expect_line "$err" "status.*start.*stop.*reset|reset.*start.*status.*stop" "allowed words named"
expect_exit 2 "no command" "$st" ctl --socket "$work/x.sock"
expect_exit 2 "neither --config nor --socket" "$st" ctl status
expect_line "$err" "--config.*--socket" "neither: both options named"
expect_exit 2 "both --config and --socket" "$st" ctl --config "$src/config/sim-cell.yaml" --socket "$work/x.sock" status
expect_exit 2 "zero timeout" "$st" ctl --socket "$work/x.sock" --timeout-s 0 status

# Config problems as the other subcommands report them: a missing file is exit 1, an invalid one 2.
expect_exit 1 "missing config" "$st" ctl --config /nonexistent/cell.yaml status
expect_line "$err" "^/nonexistent/cell.yaml: " "missing config named"
sed -e 's/^\(\s*frame_rate_hz:\).*/\1 -5/' "$src/config/sim-cell.yaml" > "$work/broken.yaml"
expect_exit 2 "invalid config" "$st" ctl --config "$work/broken.yaml" status
expect_line "$err" "^$work/broken.yaml:[0-9]+: camera\.frame_rate_hz: " "invalid config error"

# The fake daemon: one JSON line per connection, by command; logs what it received.
sock="$work/fake.sock"
cat > "$work/fake.py" <<'PY'
import os, socket, sys
path, log = sys.argv[1:3]
replies = {"status": '{"ok":true,"state":"IDLE"}', "start": '{"ok":false,"error":"not idle"}',
           "stop": "this is not json", "reset": '{"ok":false}'}
s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
s.bind(path)
s.listen(4)
open(path + ".ready", "w").close()
while True:
    c, _ = s.accept()
    data = b""
    while not data.endswith(b"\n"):
        chunk = c.recv(300)
        if not chunk:
            break
        data += chunk
    with open(log, "ab") as f:
        f.write(data)
    c.sendall(replies.get(data.decode().strip(), '{"ok":false,"error":"unknown"}').encode() + b"\n")
    c.close()
PY
timeout 20 /usr/bin/python3 "$work/fake.py" "$sock" "$work/received" & fake=$!
for _ in $(seq 100); do [ -e "$sock.ready" ] && break; sleep 0.05; done
[ -e "$sock.ready" ] || fail "the fake daemon did not start"

expect_exit 0 "status" "$st" ctl --socket "$sock" status
[ "$(cat "$out")" = '{"ok":true,"state":"IDLE"}' ] || fail "status: stdout is not the reply line: $(cat "$out")"
[ -s "$err" ] && fail "status: something on stderr: $(cat "$err")"

expect_exit 1 "refused start" "$st" ctl --socket "$sock" start
[ "$(cat "$out")" = '{"ok":false,"error":"not idle"}' ] || fail "start: stdout is not the reply line: $(cat "$out")"
[ "$(cat "$err")" = "seamtrack ctl: not idle" ] || fail "start: stderr is not the daemon's error: $(cat "$err")"

expect_exit 1 "reply not JSON" "$st" ctl --socket "$sock" stop
expect_line "$err" "^seamtrack ctl: .*not a JSON object: 'this is not json'" "reply not JSON quoted"

expect_exit 1 "refused without an error" "$st" ctl --socket "$sock" reset
expect_line "$err" "^seamtrack ctl: .*reset" "refusal without error names the command"

# --config takes the socket from control.socket_path.
sed -e "s|^\(\s*socket_path:\).*|\1 $sock|" "$src/config/sim-cell.yaml" > "$work/cell.yaml"
expect_exit 0 "status via --config" "$st" ctl --config "$work/cell.yaml" --timeout-s 5 status
[ "$(cat "$out")" = '{"ok":true,"state":"IDLE"}' ] || fail "status via --config: stdout: $(cat "$out")"

# What the daemon received: the command words, one line each.
[ "$(cat "$work/received")" = "$(printf 'status\nstart\nstop\nreset\nstatus')" ] ||
  fail "the fake daemon received: $(od -c "$work/received" | head -5)"
kill "$fake" 2>/dev/null; wait "$fake" 2>/dev/null

# A daemon that accepts but never answers: exit 4 after --timeout-s.
mute="$work/mute.sock"
timeout 10 /usr/bin/python3 -c '
import socket, sys, time
s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
s.bind(sys.argv[1]); s.listen(4)
open(sys.argv[1] + ".ready", "w").close()
time.sleep(9)' "$mute" & muted=$!
for _ in $(seq 100); do [ -e "$mute.ready" ] && break; sleep 0.05; done
start_ns=$(date +%s%N)
expect_exit 4 "no reply" "$st" ctl --socket "$mute" --timeout-s 0.3 status
expect_line "$err" "^seamtrack ctl: no reply from $mute within 0.3 s" "no reply message"
elapsed_ms=$(( ($(date +%s%N) - start_ns) / 1000000 ))
[ "$elapsed_ms" -lt 2000 ] || fail "no reply: took $elapsed_ms ms with --timeout-s 0.3"
kill "$muted" 2>/dev/null; wait "$muted" 2>/dev/null
finish
