"""A sweep across hosts: the Dask scheduler, two workers and the client each in a
network namespace of its own (separate hosts as far as the network goes: one
bridge between them, no loopback in common), the runs done by both workers.

Needs root (network namespaces, iproute2); the namespaces are this test's own
and are removed at its end, with every process it started (by PID).
"""

import json
import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import biocosim

from conftest import ROOT

JUMP = ROOT / "experiments" / "jump.toml"
VENV_BIN = Path(sys.executable).parent
SUBNET = "10.78.{}.{}"


def ip(*args):
    r = subprocess.run(["ip", *args], capture_output=True, text=True)
    assert r.returncode == 0, f"ip {' '.join(args)}: {r.stderr}"


def may_make_namespaces():
    if os.geteuid() != 0:
        return f"uid {os.geteuid()} is not root"
    if shutil.which("ip") is None:
        return "no ip command (setup.sh installs iproute2)"
    return None


@pytest.fixture
def hosts():
    why = may_make_namespaces()
    if why:
        pytest.skip(f"network namespaces: {why}")
    pid = os.getpid()
    net = pid % 250
    names = {role: f"bc-{role}-{pid}" for role in ("hub", "scheduler", "w1", "w2", "client")}
    addresses = {}
    made = []
    try:
        for ns in names.values():
            ip("netns", "add", ns)
            made.append(ns)
            ip("-n", ns, "link", "set", "lo", "up")
        hub = names["hub"]
        ip("-n", hub, "link", "add", "br0", "type", "bridge")
        ip("-n", hub, "link", "set", "br0", "up")
        for k, role in enumerate(("scheduler", "w1", "w2", "client"), start=2):
            ns, port, addr = names[role], f"p{k}", SUBNET.format(net, k)
            # Made in the namespaces directly: no name meets the host's.
            ip("link", "add", "eth0", "netns", ns, "type", "veth", "peer", "name", port, "netns", hub)
            ip("-n", hub, "link", "set", port, "master", "br0")
            ip("-n", hub, "link", "set", port, "up")
            ip("-n", ns, "addr", "add", f"{addr}/24", "dev", "eth0")
            ip("-n", ns, "link", "set", "eth0", "up")
            addresses[role] = addr
        yield names, addresses
    finally:
        for ns in made:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def in_ns(ns, *cmd, **kw):
    return subprocess.Popen(["ip", "netns", "exec", ns, *cmd], **kw)


def test_a_sweep_runs_on_workers_on_other_hosts(hosts, tmp_path):
    names, addr = hosts
    scheduler = f"tcp://{addr['scheduler']}:8786"
    procs = []
    logs = []

    def start(ns, *cmd):
        log = open(tmp_path / f"{ns}.log", "w")
        logs.append(log)
        p = in_ns(ns, *cmd, stdout=log, stderr=subprocess.STDOUT)
        procs.append(p)
        return p

    try:
        start(names["scheduler"], str(VENV_BIN / "dask"), "scheduler", "--host", addr["scheduler"],
              "--port", "8786", "--no-dashboard")
        for w in ("w1", "w2"):
            start(names[w], str(VENV_BIN / "dask"), "worker", scheduler, "--host", addr[w], "--nthreads", "1",
                  "--nworkers", "1", "--no-dashboard", "--name", w)
        script = tmp_path / "client.py"
        out = tmp_path / "out"
        overrides = [{"ground.preset": p, "jumper.tip_height0": h} for p, h in
                     [(0, 0.001382231), (1, 0.000913336), (2, 0.000915448), (3, -0.004208147),
                      (4, -0.000056586), (0, 0.001132231)]]
        script.write_text(textwrap.dedent(f"""
            import json, sys
            from distributed import Client
            import biocosim
            with Client({scheduler!r}, timeout=120) as client:
                client.wait_for_workers(2, timeout=120)
                summary = biocosim.sweep({str(JUMP)!r}, {overrides!r}, client=client, out={str(out)!r},
                                         progress=False)
            print(json.dumps({{"status": list(summary["status"]), "worker": list(summary["worker"]),
                              "height": list(summary["jump_height_m"])}}))
        """))
        client = in_ns(names["client"], sys.executable, str(script), stdout=subprocess.PIPE,
                       stderr=subprocess.PIPE, text=True)
        procs.append(client)
        stdout, stderr = client.communicate(timeout=600)
        assert client.returncode == 0, stderr
        result = json.loads(stdout.strip().splitlines()[-1])
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for log in logs:
            log.close()
    assert result["status"] == ["ok"] * 6, result
    # Both workers ran runs, each from its own host's address.
    used = {w.rsplit(":", 1)[0] for w in result["worker"]}
    assert used == {f"tcp://{addr['w1']}", f"tcp://{addr['w2']}"}, result["worker"]
    # The numbers are those of a run on this host.
    ref = biocosim.run(JUMP, set=overrides[2])
    assert result["height"][2] == ref.attrs["summary"]["metrics"]["jump_height_m"]
