#!/usr/bin/env python3
"""HTTP limits of `sunfarm serve`, measured from outside: fds and RSS under 200
slowloris connections, a 4,000-part deep and a flat upload (time, disk,
inodes), RSS with 8 concurrent previews of a queued 8192x8192 job, HEAD time.
Usage: python3 benches/http_limits.py target/release/sunfarm [serve flags]
(WHAT=slow,deep,preview picks parts)."""
import os, socket, subprocess, sys, tempfile, threading, time, http.client, uuid

BIN = sys.argv[1]
EXTRA = sys.argv[2:]


def rss_kb(pid, field="VmRSS"):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    return -1


def fds(pid):
    return len(os.listdir(f"/proc/{pid}/fd"))


def start(data, threads="0"):
    port = 18000 + os.getpid() % 1000
    p = subprocess.Popen([BIN, "serve", "--listen", f"127.0.0.1:{port}", "--data", data,
                          "--threads", threads] + EXTRA,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(200):
        try:
            c = http.client.HTTPConnection("127.0.0.1", port, timeout=2)
            c.request("GET", "/readyz")
            if c.getresponse().status == 200:
                return p, port
        except OSError:
            pass
        time.sleep(0.05)
    raise SystemExit("server did not start")


def healthz(port):
    t = time.time()
    try:
        c = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
        c.request("GET", "/healthz")
        return c.getresponse().status, time.time() - t
    except OSError as e:
        return str(e), time.time() - t


def slowloris(port, pid, n=200, wait=15):
    base = fds(pid)
    socks = []
    for _ in range(n):
        s = socket.create_connection(("127.0.0.1", port))
        s.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-a: ")
        socks.append(s)
    time.sleep(1)
    peak = fds(pid)
    time.sleep(wait)
    after = fds(pid)
    print(f"slowloris {n}: fds idle {base}, after 1 s {peak}, after {wait + 1} s {after}; "
          f"RSS {rss_kb(pid) // 1024} MB; healthz {healthz(port)}")
    for s in socks:
        s.close()


def multipart(parts):
    b = uuid.uuid4().hex
    out = []
    for name, fname, data in parts:
        out.append(f"--{b}\r\nContent-Disposition: form-data; name=\"{name}\"; filename=\"{fname}\"\r\n"
                   f"Content-Type: application/octet-stream\r\n\r\n".encode() + data + b"\r\n")
    out.append(f"--{b}--\r\n".encode())
    return b, b"".join(out)


def du(path):
    return int(subprocess.check_output(["du", "-sk", path]).split()[0])


def inodes(path):
    return sum(len(d) + len(f) for _, d, f in os.walk(path))


SCENE = b"image { resolution 64 48 aa 0 0 }\ncamera { type pinhole eye 0 0 -5 target 0 0 0 up 0 1 0 fov 45 aspect 1.333 }\nobject { shader none type sphere c 0 0 0 r 1 }\n"


def deep_upload(port, data, n=4000, deep=True):
    parts = [("scene", "s.sc", SCENE)]
    for i in range(n):
        parts.append(("asset", f"d{i}/e/f/g/h" if deep else f"f{i}", b"x" * 80))
    b, body = multipart(parts)
    before = du(data)
    t = time.time()
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=600)
    c.request("POST", "/v1/jobs", body=body,
              headers={"Content-Type": f"multipart/form-data; boundary={b}"})
    r = c.getresponse()
    msg = r.read()[:200]
    dt = time.time() - t
    print(f"{n}-part {'deep' if deep else 'flat'} upload ({len(body) // 1024} KB): {r.status} in {dt:.2f} s, "
          f"data folder +{(du(data) - before) // 1024} MB, {inodes(data + '/jobs')} inodes under jobs/ ({msg!r})")


def preview_rss(port, pid):
    scene = SCENE.replace(b"64 48", b"8192 8192")
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
    c.request("POST", "/v1/jobs", body=scene, headers={"Content-Type": "text/plain"})
    r = c.getresponse()
    import json
    job = json.loads(r.read())
    jid = job["id"]
    idle = rss_kb(pid)
    peak = [idle]
    stop = False

    def sample():
        while not stop:
            peak[0] = max(peak[0], rss_kb(pid))
            time.sleep(0.005)
    th = threading.Thread(target=sample)
    th.start()
    times = []

    def one():
        t = time.time()
        c = http.client.HTTPConnection("127.0.0.1", port, timeout=600)
        c.request("GET", f"/v1/jobs/{jid}/preview.png")
        r = c.getresponse()
        body = r.read()
        times.append((r.status, len(body), round(time.time() - t, 2)))
    t0 = time.time()
    ws = [threading.Thread(target=one) for _ in range(8)]
    for w in ws:
        w.start()
    for w in ws:
        w.join()
    total = time.time() - t0
    stop = True
    th.join()
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
    c.request("HEAD", f"/v1/jobs/{jid}/preview.png")
    t = time.time()
    r = c.getresponse()
    r.read()
    head = time.time() - t
    print(f"8 concurrent previews of a queued 8192x8192 job: RSS idle {idle // 1024} MB, peak {peak[0] // 1024} MB "
          f"(VmHWM {rss_kb(pid, 'VmHWM') // 1024} MB), all done in {total:.2f} s, responses {times}; HEAD {r.status} in {head * 1000:.0f} ms")


def main():
    what = os.environ.get("WHAT", "slow,deep,preview").split(",")
    with tempfile.TemporaryDirectory() as d:
        data = d + "/data"
        p, port = start(data)
        try:
            if "slow" in what:
                slowloris(port, p.pid)
            if "deep" in what:
                deep_upload(port, data, 4000, True)
                deep_upload(port, data, 4000, False)
            if "preview" in what:
                preview_rss(port, p.pid)
        finally:
            p.terminate()
            p.wait()


main()
