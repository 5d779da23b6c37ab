"""Knowledge base over 80, 1,000 and 10,000 episodes (issue 13, and issue 12's isolation row).

    .venv/bin/python benchmarks/kb_scale.py                          # 80 and 1,000 episodes
    .venv/bin/python benchmarks/kb_scale.py --reuse                  # rerun on the same stores
    .venv/bin/python benchmarks/kb_scale.py --reuse --sizes 80 1000 10000 --store out/episodes

Stores (under --root, /tmp/kbscale by default, never in the repository):

- a *pool* of --pool distinct synthetic episodes (``query_speed.synthetic_one``: 200 particles,
  10 s logged on change at 100 Hz, sized like the games' episodes), written once with
  ``write_episode``;
- one store per size whose episode folders hold HARD LINKS to the pool's Parquet tables
  (world, contacts, inputs) and a meta.json of their own: the first --pool episodes keep the
  pool's ids, every further one is a copy ``syn-NNN-cKKKKK`` with a new ``episode_id``. The
  index stamp covers meta.json's bytes, so ``taskgames index`` indexes every copy for real
  (reads its tables, builds its timeline, writes its index files). Only the table bytes are
  shared; the intervals are the same as the pool episode's, so growth in answers is linear.

Per size: index time per episode (``taskgames index`` as a subprocess; wall and CPU with its
worker processes; when every index is already fresh, the last real indexing of that store is
shown, from ``.kbscale-index.json`` beside it). The store's own cache (``<store>/.taskgames``,
the knowledge base's facts files) is removed from stores under --root first (--keep-cache
keeps it), so that the first cold query and the first load start from the indexes alone. Then:
cold ``taskgames query "timeline(TL)" --store S --json`` as a whole process (the first run
apart, then the median of --cold-repeat); in a fresh Python process, the first
``KnowledgeBase.from_store`` after indexing (cache removed again), its resident memory (VmRSS
of this process and of the query worker, minus an empty knowledge base) and a second load; in
another fresh process, the load on the cached store, its memory, the warm query (median of
--warm-repeat) and the paper's three queries counted inside Prolog (``aggregate_all(count,
(G), N)``) and with the answers in Python, median of --repeat full runs, wall and CPU (this
process + the worker's run time from /proc/PID/task/*/schedstat, in ns). At the smallest size also
issue 12's row: isolated worker vs in-process (interleaved), and the time for a killed worker to
serve again. --store DIR adds a real store as one more row.

Everything is printed as tables (with the goals), written as JSON (--json-out), as markdown
(--md-out) and plotted (--plot). The git commit (and whether src/ had uncommitted changes) is
recorded: the numbers belong to the code in the working tree, or with --code REV to a snapshot
of that commit (for measuring while src/ is being edited). Reruns with --reuse keep the pool,
the stores and their indexes (about 4 minutes for 80 and 1,000 on 2 cores).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import gc
import hashlib
import json
import math
import os
import re
import resource
import shutil
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
TABLES = ("world.parquet", "contacts.parquet", "inputs.parquet")
INDEX_NAMES = ("timeline.json", "timeline.parquet", "bodies.parquet")
CACHE = ".taskgames"
"""A store's own caches (the knowledge base's facts files); removed from the synthetic stores
before their first cold query unless --keep-cache."""
WARM_GOAL = "timeline(TL)"
LIMIT = 10_000_000
"""Answers a query may return here (the API's default of 100,000 would cut III-C at 1,000
episodes: the pour rule is proved once per poured particle)."""
MB = 2**20
GOALS = {
    "rss_mb_per_ep": 1.0,       # loaded KB, every size
    "cold_s_at_1000": 3.0,      # taskgames query, whole process, 1,000 episodes
    "warm_ms": 200.0,           # repeated query through a loaded KB
    "load_s_at_80": 1.0,        # build + load after indexing, 80 episodes
    "paper_ms_at_80": 100.0,    # each paper query with answers in Python, 80 episodes
    "isolation_ms": 20.0,       # worker over in-process, per query, 80 episodes
    "restart_s": 2.0,           # killed worker back serving, 80 episodes
}
CLK = os.sysconf("SC_CLK_TCK")
CLOCK = "cpu"
"""Which times the markdown table, the growth table, the goals and the plot use (--clock):
CPU on a shared machine, where the wall clock measures the others' load too."""


def clk(key: str) -> str:
    """``key`` ('wall_s', 'wall_ms') of the clock the summaries use."""
    return key.replace("wall", "cpu") if CLOCK == "cpu" else key


# --- small helpers ------------------------------------------------------------------------
def rss_bytes(pid: int | str | None = "self") -> int:
    if pid is None:  # no worker (in-process)
        return 0
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    return 0


def proc_cpu(pid: int | None) -> float:
    """CPU seconds of a live process (0 for None): the scheduler's run time of its threads in
    nanoseconds (/proc/PID/task/*/schedstat), else utime + stime, which count in ticks of
    10 ms and made a warm query of 1 ms read as 0 or 10.
    """
    if pid is None:
        return 0.0
    try:
        return sum(int((t / "schedstat").read_text().split()[0])
                   for t in Path(f"/proc/{pid}/task").iterdir()) / 1e9
    except (OSError, ValueError, IndexError):
        pass
    text = Path(f"/proc/{pid}/stat").read_text()
    f = text[text.rindex(")") + 2:].split()
    return (int(f[11]) + int(f[12])) / CLK  # fields 14 and 15 of stat(5)


def children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def git(*a: str) -> str:
    return subprocess.run(["git", *a], cwd=REPO, capture_output=True, text=True).stdout


def git_info() -> dict:
    snap = os.environ.get("KBSCALE_CODE")
    if snap:  # running on a snapshot of a commit (--code)
        return {"commit": snap, "subject": git("log", "-1", "--format=%s", snap).strip()[:100],
                "src_dirty": [], "src_diff_sha1": None,
                "code": f"snapshot of {snap[:12]} (git archive), not the working tree"}
    dirty = [ln[3:] for ln in git("status", "--porcelain", "--", "src").splitlines()]
    diff = git("diff", "HEAD", "--", "src")
    return {"commit": git("rev-parse", "HEAD").strip(),
            "subject": git("log", "-1", "--format=%s").strip()[:100],
            "src_dirty": dirty,
            "src_diff_sha1": hashlib.sha1(diff.encode()).hexdigest()[:12] if diff else None,
            "code": "working tree"}


def use_snapshot(rev: str, root: Path) -> None:
    """Re-run this script on ``git archive REV src`` (under ROOT/code-SHA), so that edits in
    the working tree during the run change nothing."""
    sha = git("rev-parse", "--verify", f"{rev}^{{commit}}").strip()
    if not sha:
        raise SystemExit(f"--code {rev}: not a commit")
    d = root / f"code-{sha[:12]}"
    if not (d / "src" / "taskgames" / "__init__.py").is_file():
        tmp = root / f".code-{os.getpid()}"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        arch = subprocess.run(["git", "archive", sha, "src"], cwd=REPO, capture_output=True,
                              check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(tmp)], input=arch, check=True)
        shutil.rmtree(d, ignore_errors=True)
        os.replace(tmp, d)
    env = dict(os.environ, KBSCALE_CODE=sha,
               PYTHONPATH=os.pathsep.join([str(d / "src")]
                                          + [p for p in [os.environ.get("PYTHONPATH")] if p]))
    os.execve(sys.executable, [sys.executable, __file__, *sys.argv[1:]], env)


def median(xs: list[float]) -> float:
    return statistics.median(xs) if xs else float("nan")


def taskgames_bin() -> str:
    exe = Path(sys.executable).with_name("taskgames")
    return str(exe) if exe.exists() else "taskgames"


def fmt(x: float | None, d: int = 1) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return f"{x:,.{d}f}"


def table(headers: list[str], rows: list[list], title: str | None = None) -> str:
    cells = [[str(c) for c in r] for r in rows]
    w = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h)
         for i, h in enumerate(headers)]
    out = [title] if title else []
    out.append("  ".join(h.rjust(w[i]) if i else h.ljust(w[i]) for i, h in enumerate(headers)))
    out.append("  ".join("-" * x for x in w))
    for r in cells:
        out.append("  ".join(c.rjust(w[i]) if i else c.ljust(w[i]) for i, c in enumerate(r)))
    return "\n".join(out)


def md_table(headers: list[str], rows: list[list]) -> str:
    out = ["| " + " | ".join(headers) + " |",
           "|" + "|".join("---" if i == 0 else "---:" for i in range(len(headers))) + "|"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


# --- stores -------------------------------------------------------------------------------
def build_pool(root: Path, n: int, particles: int, rate: float, reuse: bool) -> Path:
    """The pool of ``n`` distinct synthetic episodes, written once."""
    pool = root / f"pool-{n}-p{particles}-r{rate:g}"
    marker = pool / ".kbscale-pool.json"
    if reuse and marker.is_file():
        print(f"pool: reusing {pool}")
        return pool
    from taskgames.record.episode import write_episode
    from taskgames.record.store import EpisodeStore

    sys.path.insert(0, str(HERE))
    from query_speed import synthetic_one

    if pool.exists():
        shutil.rmtree(pool)
    EpisodeStore.create(pool)
    t0 = time.perf_counter()
    for i in range(n):
        ep = synthetic_one(i, particles, rate)
        write_episode(pool / ep.meta["episode_id"], ep.meta, ep.world, ep.contacts, ep.inputs)
        print(f"\rpool: writing {i + 1}/{n}", end="", flush=True)
    secs = time.perf_counter() - t0
    marker.write_text(json.dumps({"n": n, "particles": particles, "rate": rate,
                                  "seconds": secs}))
    print(f"\rpool: {n} episodes written in {secs:.1f} s to {pool}")
    return pool


def pool_ids(pool: Path) -> list[str]:
    return sorted(p.name for p in pool.iterdir() if (p / "meta.json").is_file())


def make_store(root: Path, pool: Path, n: int, reuse: bool) -> Path:
    """A store of ``n`` episodes: hard links to the pool's tables, a meta.json each."""
    from taskgames.record.store import EpisodeStore

    store = root / "stores" / pool.name / f"s{n}"
    marker = store / ".kbscale-store.json"
    if reuse and marker.is_file() and json.loads(marker.read_text()).get("n") == n:
        print(f"store {n}: reusing {store}")
        return store
    if store.exists():
        shutil.rmtree(store)
    EpisodeStore.create(store)
    ids = pool_ids(pool)
    t0 = time.perf_counter()
    for k in range(n):
        src_id = ids[k % len(ids)]
        src = pool / src_id
        new_id = src_id if k < len(ids) else f"{src_id}-c{k:05d}"
        dst = store / new_id
        dst.mkdir()
        for name in TABLES:
            os.link(src / name, dst / name)
        if new_id == src_id:
            os.link(src / "meta.json", dst / "meta.json")
        else:
            meta = json.loads((src / "meta.json").read_text(encoding="utf-8"))
            meta["episode_id"] = new_id
            with open(dst / "meta.json", "w", encoding="utf-8") as fh:
                json.dump(meta, fh, indent=1, allow_nan=False)
    marker.write_text(json.dumps({"n": n, "pool": str(pool)}))
    print(f"store {n}: {n} episode folders made in {time.perf_counter() - t0:.1f} s "
          f"({store})")
    return store


def disk_usage(store: Path, pool: Path | None) -> dict:
    """Bytes: apparent (as if every file were its own copy), new (inodes not in the pool),
    index files, tables, meta.json."""
    pool_inodes: set[tuple[int, int]] = set()
    if pool is not None:
        for dp, _, fs in os.walk(pool):
            for f in fs:
                st = os.lstat(os.path.join(dp, f))
                pool_inodes.add((st.st_dev, st.st_ino))
    seen: set[tuple[int, int]] = set()
    out = {"apparent": 0, "new": 0, "index": 0, "tables": 0, "meta": 0, "cache": 0}
    for dp, _, fs in os.walk(store):
        for f in fs:
            st = os.lstat(os.path.join(dp, f))
            out["apparent"] += st.st_size
            if ".taskgames" in Path(dp).relative_to(store).parts:
                out["cache"] += st.st_size
            elif f in INDEX_NAMES:
                out["index"] += st.st_size
            elif f in TABLES:
                out["tables"] += st.st_size
            elif f == "meta.json":
                out["meta"] += st.st_size
            key = (st.st_dev, st.st_ino)
            if key not in seen and key not in pool_inodes:
                seen.add(key)
                out["new"] += st.st_blocks * 512
    return out


_INDEX_LINE = re.compile(r"(\d+) indexed, (\d+) reused, (\d+) skipped")
_CACHE_LINE = re.compile(r"facts cache of (\d+) timelines ready in ([\d.]+) s")


def run_index(store: Path, force: bool) -> dict:
    """``taskgames index --store S`` as a subprocess: wall, CPU (with its workers), counts.

    When everything was fresh (nothing built), the last real indexing of this store (kept in
    ``.kbscale-index.json`` beside it) is reported, with the check time of this run."""
    cmd = [taskgames_bin(), "index", "--store", str(store)] + (["--force"] if force else [])
    c0, t0 = children_cpu(), time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    wall, cpu = time.perf_counter() - t0, children_cpu() - c0
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stdout}\n{p.stderr}")
    m = _INDEX_LINE.search(p.stdout)
    built, reused, skipped = (int(g) for g in m.groups()) if m else (-1, -1, -1)
    c = _CACHE_LINE.search(p.stdout)  # `taskgames index` may also compile the KB's cache
    run = {"wall_s": wall, "cpu_s": cpu, "built": built, "reused": reused,
           "skipped": skipped, "cache_s": float(c.group(2)) if c else None,
           "stdout": p.stdout.strip(), "stderr_tail": p.stderr.strip()[-300:]}
    record = store / ".kbscale-index.json"
    if built > 0:
        run["commit"] = git_info()["commit"]
        run["date"] = _dt.datetime.now().isoformat(timespec="seconds")
        run["probe"] = index_probe(store)
        try:
            record.write_text(json.dumps(run))
        except OSError:
            pass
        return {"now": run, "measured": run, "measured_now": True}
    return {"now": run, "measured": index_record(store), "measured_now": False}


def index_probe(store: Path) -> dict[str, int]:
    """mtime_ns of the first and last episodes' timeline.json: tells whether the indexes were
    rebuilt since they were timed (e.g. by someone else's `taskgames index`)."""
    ds = sorted(p for p in store.iterdir() if (p / "timeline.json").is_file())
    return {d.name: (d / "timeline.json").stat().st_mtime_ns for d in ds[:1] + ds[-1:]}


def index_record(store: Path) -> dict | None:
    """The last timed indexing of ``store`` if its indexes are still the ones it wrote."""
    record = store / ".kbscale-index.json"
    if not record.is_file():
        return None
    old = json.loads(record.read_text())
    return old if old.get("probe") == index_probe(store) else None


def cold_queries(store: Path, n: int, repeat: int, timeout: float) -> dict:
    """``taskgames query "timeline(TL)" --store S --json`` as whole processes."""
    cmd = [taskgames_bin(), "query", WARM_GOAL, "--store", str(store), "--json",
           "--timeout", f"{timeout:g}", "--limit", str(LIMIT)]
    runs = []
    for _ in range(1 + repeat):
        c0, t0 = children_cpu(), time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True)
        wall, cpu = time.perf_counter() - t0, children_cpu() - c0
        run = {"wall_s": wall, "cpu_s": cpu}
        if p.returncode != 0:
            run["error"] = f"status {p.returncode}: {p.stderr.strip()[-500:]}"
        else:
            answers = len(json.loads(p.stdout)["answers"])
            if answers != n:
                run["error"] = f"{answers} answers, expected {n}"
        runs.append(run)
        if "error" in run:
            print(f"cold query failed after {wall:.1f} s: {run['error']}", flush=True)
            break  # the next runs would repeat the same failure
    ok = [r for r in runs[1:] if "error" not in r]
    return {"first": runs[0], "runs": runs[1:],
            "wall_s": median([r["wall_s"] for r in ok]) if ok else float("nan"),
            "cpu_s": median([r["cpu_s"] for r in ok]) if ok else float("nan")}


# --- measuring one store in a fresh process -----------------------------------------------
def timed_query(kb, goal: str, timeout: float) -> tuple[float, float, list]:
    """One full query: wall, CPU of this process plus the worker's, the answers."""
    pid = kb.worker_pid
    w0, c0, k0 = time.perf_counter(), time.process_time(), proc_cpu(pid)
    out = kb.query(goal, timeout=timeout, limit=LIMIT)
    if kb.truncated:
        raise SystemExit(f"{goal}: more than {LIMIT:,} answers")
    w, c = time.perf_counter() - w0, time.process_time() - c0
    k = proc_cpu(pid) - k0 if pid is not None and kb.worker_pid == pid else 0.0
    return w, c + k, out


def query_stats(kb, goal: str, repeat: int, timeout: float) -> dict:
    walls, cpus, out = [], [], None
    for _ in range(repeat):
        # The last run's answers are let go before the next is timed: held, III-D's at 10,000
        # episodes (about 2 GB of lists) doubled the caller's CPU for building the next ones.
        out = None
        w, c, out = timed_query(kb, goal, timeout)
        walls.append(w)
        cpus.append(c)
    return {"wall_ms": 1e3 * median(walls), "cpu_ms": 1e3 * median(cpus),
            "wall_ms_all": [1e3 * x for x in walls], "answers": len(out), "result": out}


def _empty_kb_rss() -> dict:
    from taskgames.kb import POUR_RULE, KnowledgeBase

    gc.collect()
    kb0 = KnowledgeBase([], rules=[POUR_RULE])
    kb0.query(WARM_GOAL)
    base = {"caller": rss_bytes(), "worker": rss_bytes(kb0.worker_pid)}
    kb0.close()
    return base


def _load(store: str, **kw):
    from taskgames.kb import POUR_RULE, KnowledgeBase

    # Children that ended count too: the process that writes the facts without a cache and
    # the worker that compiles the .qlf.
    w0, c0, k0 = time.perf_counter(), time.process_time(), children_cpu()
    kb = KnowledgeBase.from_store(store, rules=[POUR_RULE], progress=False, **kw)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0 + children_cpu() - k0
    return kb, {"wall_s": wall, "cpu_s": cpu + proc_cpu(kb.worker_pid),
                "kb_load_seconds": getattr(kb, "load_seconds", None),
                "n_facts": getattr(kb, "n_facts", None)}


def _rss(kb, base: dict) -> dict:
    gc.collect()
    time.sleep(0.2)
    n = max(len(kb), 1)
    rss = {"caller": rss_bytes(), "worker": rss_bytes(kb.worker_pid)}
    d = {k: rss[k] - base[k] for k in rss}
    if kb.worker_pid is None:  # in-process: the facts are in the caller, no worker
        d["worker"] = 0
    per = {k: v / MB / n for k, v in d.items()}
    per["total"] = (d["caller"] + d["worker"]) / MB / n
    return {"rss": rss, "rss_empty": base, "rss_delta": d, "rss_mb_per_ep": per}


def _load_or_fallback(store: str, res: dict, key: str):
    """Load isolated; if the worker cannot start (e.g. its start-up time limit), record why
    and load in-process instead (the trusted path), so that the row still has numbers."""
    from taskgames.kb import QueryError

    kw = {"isolated": False} if res.get("mode") == "in-process" else {}
    t0 = time.perf_counter()
    try:
        kb, res[key] = _load(store, **kw)
    except QueryError as exc:
        if kw:
            raise
        res["isolated_error"] = f"{type(exc).__name__}: {exc}"
        res["isolated_failed_after_s"] = time.perf_counter() - t0
        res["mode"] = "in-process"
        print(f"  isolated load failed ({exc}); loading in-process", file=sys.stderr,
              flush=True)
        kb, res[key] = _load(store, isolated=False)
    return kb


def measure_first_load(store: str, clear: bool, res: dict) -> dict:
    """Process A: the first load after indexing (the store's cache removed when ``clear``),
    its memory, and a second load in the same process."""
    from taskgames.timeline import index as _index  # noqa: F401 (import before timing)

    res.update({"loadavg_start": os.getloadavg(), "cache_cleared": False})
    base = _empty_kb_rss()
    if clear and (Path(store) / CACHE).exists():
        shutil.rmtree(Path(store) / CACHE)
        res["cache_cleared"] = True
    kb = _load_or_fallback(store, res, "load1")
    res["n"] = len(kb)
    res.update(_rss(kb, base))
    if len(kb.query(WARM_GOAL, timeout=120, limit=LIMIT)) != res["n"]:
        raise SystemExit(f"{WARM_GOAL}: wrong number of answers")
    kb.close()
    del kb
    gc.collect()
    kb = _load_or_fallback(store, res, "load2")
    kb.close()
    return res


def measure_store(store: str, isolation: bool, args, res: dict) -> dict:
    """Process B: a new process on the indexed (and cached) store: load, memory, warm query,
    the paper's queries, and (``isolation``) issue 12's row."""
    from taskgames.kb import PAPER_QUERIES
    from taskgames.timeline import index as _index  # noqa: F401 (import before timing)

    res["loadavg_start"] = os.getloadavg()
    base = _empty_kb_rss()
    kb = _load_or_fallback(store, res, "load")
    n = len(kb)
    res["n"] = n
    res.update(_rss(kb, base))

    timed_query(kb, WARM_GOAL, args.timeout)  # the first query after the load, not counted
    warm = query_stats(kb, WARM_GOAL, args.warm_repeat, args.timeout)
    if warm["answers"] != n:
        raise SystemExit(f"{WARM_GOAL}: {warm['answers']} answers over {n} episodes")
    warm.pop("result")
    res["warm"] = warm

    paper = {}
    for name, goal in PAPER_QUERIES.items():
        v: dict = {}
        for key, g in (("prolog", f"aggregate_all(count, ({goal}), N)"), ("python", goal)):
            try:
                v[key] = query_stats(kb, g, args.repeat, args.timeout)
            except Exception as exc:  # noqa: BLE001 (a time-out or memory error is a result)
                v[key] = {"wall_ms": float("nan"), "cpu_ms": float("nan"),
                          "error": f"{type(exc).__name__}: {exc}"}
                print(f"  {name} ({key}): {v[key]['error']}", file=sys.stderr, flush=True)
        count = v["prolog"].pop("result", [{"N": None}])[0]["N"]
        answers = v["python"].pop("result", None)
        v["answers"] = len(answers) if answers is not None else (count if count is not None
                                                                 else -1)
        if answers is not None and count is not None and count != len(answers):
            raise SystemExit(f"{name}: {count} counted in Prolog, {len(answers)} answers")
        answers = None  # not held while the next query runs (III-D's: 2 GB at 10,000)
        errs = [f"{k}: {v[k]['error']}" for k in ("prolog", "python") if "error" in v[k]]
        if errs:
            v["error"] = "; ".join(errs)
        paper[name] = v
        print(f"  {name}: {v['answers']} answers, prolog {v['prolog']['wall_ms']:.1f} ms, "
              f"python {v['python']['wall_ms']:.1f} ms", file=sys.stderr, flush=True)
    res["paper"] = paper

    if isolation and kb.worker_pid is not None:
        res["isolation"] = isolation_row(kb, store, n, args)
    kb.close()
    return res


def _canon(answers: list) -> list[str]:
    return sorted(json.dumps(a, sort_keys=True) for a in answers)


def isolation_row(kb, store: str, n: int, args) -> dict:
    """Issue 12: the paper's queries isolated vs in-process, and a killed worker's restart."""
    from taskgames.kb import PAPER_QUERIES, POUR_RULE, KnowledgeBase

    w0 = time.perf_counter()
    local = KnowledgeBase.from_store(store, rules=[POUR_RULE], isolated=False, progress=False)
    out: dict = {"inprocess_load_s": time.perf_counter() - w0, "queries": {}}
    for name, goal in list(PAPER_QUERIES.items()) + [("timeline", WARM_GOAL)]:
        iso, inp, iso_c, inp_c = [], [], [], []
        same = True
        for _ in range(args.iso_repeat):  # interleaved, so that drift hits both alike
            w, c, a = timed_query(kb, goal, args.timeout)
            iso.append(w)
            iso_c.append(c)
            w, c, b = timed_query(local, goal, args.timeout)
            inp.append(w)
            inp_c.append(c)
            same = same and _canon(a) == _canon(b)
        out["queries"][name] = {"isolated_ms": 1e3 * median(iso),
                                "inprocess_ms": 1e3 * median(inp),
                                "overhead_ms": 1e3 * (median(iso) - median(inp)),
                                "isolated_cpu_ms": 1e3 * median(iso_c),
                                "inprocess_cpu_ms": 1e3 * median(inp_c),
                                "overhead_cpu_ms": 1e3 * (median(iso_c) - median(inp_c)),
                                "same_answers": same}
    restarts = []
    for _ in range(args.kills):
        pid = kb.worker_pid
        os.kill(pid, signal.SIGKILL)
        kb._worker._proc.wait()
        t0 = time.perf_counter()
        ans = kb.query(WARM_GOAL, timeout=args.timeout, limit=LIMIT)
        restarts.append(time.perf_counter() - t0)
        if len(ans) != n or kb.worker_pid == pid:
            raise SystemExit(f"after the kill: {len(ans)} answers, worker {kb.worker_pid}")
    out["restart_s"] = restarts
    out["restart_s_median"] = median(restarts)
    out["restart_s_max"] = max(restarts)
    local.close()
    return out


def measure_in_subprocess(store: Path, isolation: bool, args, *, first: bool = False,
                          clear: bool = False) -> dict:
    """Run :func:`measure_store` (or, ``first``, :func:`measure_first_load`) in a fresh
    Python process and return its numbers."""
    path = Path(args.root) / f".measure-{os.getpid()}.json"
    cmd = [sys.executable, __file__, "--_measure", str(store), "--_out", str(path),
           "--repeat", str(args.repeat), "--warm-repeat", str(args.warm_repeat),
           "--timeout", str(args.timeout), "--kills", str(args.kills),
           "--iso-repeat", str(args.iso_repeat)]
    if isolation:
        cmd.append("--_isolation")
    if first:
        cmd.append("--_first")
    if clear:
        cmd.append("--_clear")
    c0, t0 = children_cpu(), time.perf_counter()
    p = subprocess.run(cmd)
    res = json.loads(path.read_text()) if path.is_file() else {}
    path.unlink(missing_ok=True)
    if p.returncode != 0:
        res.setdefault("error", f"the measuring process ended with status {p.returncode}")
        print(f"measuring {store} failed: {res['error']}", flush=True)
    res["process"] = {"wall_s": time.perf_counter() - t0, "cpu_s": children_cpu() - c0}
    return res


# --- reporting ----------------------------------------------------------------------------
def ratio(x: float | None, goal: float) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return f"{x / goal:.2f}x {'ok' if x <= goal else 'MISSED'}"


def exponent(n1: int, y1: float, n2: int, y2: float) -> float | None:
    """b in y ~ n^b between two sizes (None where a value is missing)."""
    if any(isinstance(y, float) and math.isnan(y) for y in (y1, y2)) or not (y1 and y2) \
            or y1 <= 0 or y2 <= 0 or n1 == n2:
        return None
    return math.log(y2 / y1) / math.log(n2 / n1)


def series(rows: list[dict]) -> dict[str, list[float]]:
    """The per-size numbers the growth table and the plot use."""
    g = get
    s: dict[str, list] = {k: [] for k in (
        "n", "index_ms_ep_wall", "index_ms_ep_tl", "cache_s", "index_ms_ep_cpu", "load_s",
        "load_cpu_s", "load2_s",
        "load_new_s", "rss_mb_ep", "rss_mb_ep_first", "rss_mb_ep_new", "cold_s", "cold_first_s",
        "warm_ms", "III-C", "III-D", "IV-A", "III-C prolog", "III-D prolog", "IV-A prolog")}
    for r in rows:
        m = r.get("kb") or {}
        idx = r["index"]["measured"] or {}
        built = idx.get("built") or 0
        s["n"].append(r["n"])
        s["index_ms_ep_wall"].append(1e3 * idx["wall_s"] / built if built > 0 else float("nan"))
        s["index_ms_ep_tl"].append(1e3 * (idx["wall_s"] - (idx.get("cache_s") or 0)) / built
                                   if built > 0 else float("nan"))
        s["cache_s"].append(idx.get("cache_s") or float("nan"))
        s["index_ms_ep_cpu"].append(1e3 * idx["cpu_s"] / built if built > 0 else float("nan"))
        f = r.get("first") or {}
        s["load_s"].append(g(f, "load1", clk("wall_s")))
        s["load_cpu_s"].append(g(f, "load1", "cpu_s"))
        s["load2_s"].append(g(f, "load2", clk("wall_s")))
        s["load_new_s"].append(g(m, "load", clk("wall_s")))
        s["rss_mb_ep"].append(max(g(m, "rss_mb_per_ep", "total"),
                                  g(f, "rss_mb_per_ep", "total")))
        s["rss_mb_ep_first"].append(g(f, "rss_mb_per_ep", "total"))
        s["rss_mb_ep_new"].append(g(m, "rss_mb_per_ep", "total"))
        s["cold_s"].append(g(r, "cold_retry", clk("wall_s")) if r.get("cold_retry")
                           else g(r, "cold", clk("wall_s")))
        s["cold_first_s"].append(g(r, "cold", "first", clk("wall_s")))
        s["warm_ms"].append(g(m, "warm", clk("wall_ms")))
        for q in ("III-C", "III-D", "IV-A"):
            s[q].append(g(m, "paper", q, "python", clk("wall_ms")))
            s[f"{q} prolog"].append(g(m, "paper", q, "prolog", clk("wall_ms")))
    return s


def row_error(r: dict) -> str:
    """What failed in a row, if anything (the first error found)."""
    for part in ("cold", "first", "kb"):
        x = r.get(part) or {}
        for e in (x.get("error"), (x.get("first") or {}).get("error"), x.get("isolated_error")):
            if e:
                return f"{part}: {e}"
    return ""


def mode_note(*parts: dict) -> str:
    """' (in-process)' when a measurement fell back to the in-process KB."""
    return " (in-process)" if any(p.get("mode") == "in-process" for p in parts) else ""


def report(results: dict) -> tuple[str, str]:
    """(text for the terminal, markdown for docs/timelines.md)."""
    rows = [dict(r, label=r["label"] + " (merged)") if r.get("merged_from") else r
            for r in results["rows"]]
    results = dict(results, rows=rows)
    g = results["git"]
    lines = [f"code: {g['code']}; git {g['commit'][:12]} ({g['subject']})"
             + (f"; uncommitted in src/: {', '.join(g['src_dirty'])} (diff {g['src_diff_sha1']})"
                if g["src_dirty"] else "; src/ clean"),
             f"{results['machine']}; load average at start {results['loadavg_start'][0]:.2f} "
             f"{results['loadavg_start'][1]:.2f} {results['loadavg_start'][2]:.2f};"
             + _speed_note(results),
             results["method"], ""]

    def rows_of(width: int, fn) -> tuple[list[list], list[str]]:
        """fn(row) -> table rows; a row whose numbers are missing (a failed step) becomes
        one 'failed' line and a note."""
        out, notes = [], []
        for r in rows:
            try:
                out += fn(r)
            except (KeyError, TypeError, ZeroDivisionError, ValueError, IndexError) as exc:
                out.append([r["label"], fmt(r.get("n"), 0), "failed"] + [""] * (width - 3))
                notes.append(f"  {r['label']}: {row_error(r) or repr(exc)}")
        return out, notes

    def add(headers: list[str], fn, title: str) -> None:
        t, notes = rows_of(len(headers), fn)
        lines.append(table(headers, t, title))
        lines.extend(notes)
        lines.append("")

    def index_rows(r):
        idx, now, n = r["index"]["measured"], r["index"]["now"], r["n"]
        when = "now" if r["index"]["measured_now"] else (
            f"earlier ({idx['date']}, {idx['commit'][:8]})" if idx else "not measured")
        du = r["disk"]
        per = idx and idx["built"] > 0
        tl = idx["wall_s"] - (idx.get("cache_s") or 0) if idx else None
        return [[r["label"], fmt(n, 0), fmt(idx["built"] if idx else None, 0),
                 fmt(idx["wall_s"] if idx else None), fmt(idx["cpu_s"] if idx else None),
                 fmt(1e3 * tl / idx["built"] if per else None),
                 fmt(1e3 * idx["cpu_s"] / idx["built"] if per else None),
                 fmt(idx.get("cache_s") if idx else None),
                 when, fmt(now["wall_s"], 2), fmt(now.get("cache_s")),
                 fmt(du["apparent"] / MB / n, 2), fmt(du["index"] / 1024 / n, 0),
                 fmt(du["cache"] / MB, 1), fmt(du["new"] / MB, 0)]]
    add(["store", "episodes", "built", "index s", "CPU s", "ms/ep", "CPU ms/ep", "cache s",
         "indexed", "this run s", "cache s", "MB/ep (apparent)", "index kB/ep", "KB cache MB",
         "new MB on disk"],
        index_rows,
        "1. indexing (`taskgames index`, a subprocess, 2 workers; CPU includes the workers): "
        "index s / CPU s = the whole command when it built the indexes, ms/ep = its wall "
        "without the facts-cache step it ends with (cache s); 'this run' = the command in "
        "this invocation (only checks when every index was fresh; the store's .taskgames/ "
        "cache was removed before it unless --keep-cache)")

    def load_rows(r):
        f, m, n = r["first"], r["kb"], r["n"]
        facts = f["load1"]["n_facts"]
        return [[r["label"] + mode_note(f, m), fmt(n, 0),
                 "-" if facts is None else f"{facts:,}",
                 "yes" if f["cache_cleared"] else "no",
                 fmt(f["load1"]["wall_s"], 2), fmt(f["load1"]["cpu_s"], 2),
                 fmt(f["load2"]["wall_s"], 2), fmt(f["load2"]["cpu_s"], 2),
                 fmt(m["load"]["wall_s"], 2), fmt(m["load"]["cpu_s"], 2),
                 fmt(1e3 * f["load1"]["wall_s"] / n, 2)]]
    add(["store", "episodes", "facts", "cache removed", "1st load s", "CPU s", "2nd load s",
         "CPU s", "new process s", "CPU s", "1st ms/ep"], load_rows,
        "2. KnowledgeBase.from_store(S, rules=[POUR_RULE]) after indexing, wall and CPU "
        "(this process + the worker): 1st = a fresh process loading from the indexes with the "
        "store's KB cache removed first where it says so (it builds the cache), 2nd = again in "
        "the same process, new process = a fresh process on the cached store (where the "
        "queries below run)")

    def rss_rows(r):
        out = []
        for what, m in (("1st load", r["first"]), ("new process", r["kb"])):
            rp = m["rss_mb_per_ep"]
            out.append([r["label"] + mode_note(m), fmt(r["n"], 0), what,
                        fmt(m["rss"]["caller"] / MB, 0),
                        fmt(m["rss"]["worker"] / MB, 0), fmt(m["rss_delta"]["caller"] / MB, 1),
                        fmt(m["rss_delta"]["worker"] / MB, 1), fmt(rp["caller"], 3),
                        fmt(rp["worker"], 3), fmt(rp["total"], 3),
                        ratio(rp["total"], GOALS["rss_mb_per_ep"])])
        return out
    e = next((r["kb"]["rss_empty"] for r in rows if "rss_empty" in r.get("kb", {})),
             {"caller": float("nan"), "worker": float("nan")})
    add(["store", "episodes", "KB", "caller MB", "worker MB", "caller +MB", "worker +MB",
         "caller MB/ep", "worker MB/ep", "MB/ep", "vs 1 MB/ep"], rss_rows,
        "3. resident memory of the loaded KB: VmRSS of this process and of the query "
        f"worker, minus an empty KB (caller {e['caller'] / MB:.0f} MB, worker "
        f"{e['worker'] / MB:.0f} MB)")

    def cold_rows(r):
        c, w, n = r["cold"], r["kb"]["warm"], r["n"]
        first = c["first"]
        again = r.get("cold_retry") or {}
        med = c if not again else again
        mark = " (again)" if again else ""
        return [[r["label"] + mode_note(r["kb"]), fmt(n, 0),
                 fmt(first["wall_s"], 2) + (" (failed)" if first.get("error") else ""),
                 fmt(first["cpu_s"], 2), fmt(med["wall_s"], 2) + mark, fmt(med["cpu_s"], 2),
                 ratio(med["wall_s"], GOALS["cold_s_at_1000"]) if n == 1000 else "-",
                 fmt(w["wall_ms"], 1), fmt(w["cpu_ms"], 1),
                 ratio(w["wall_ms"], GOALS["warm_ms"])]]
    add(["store", "episodes", "1st cold s", "CPU s", "cold s", "CPU s", "vs 3 s at 1,000",
         "warm ms", "CPU ms", "vs 200 ms"], cold_rows,
        f"4-5. `taskgames query \"{WARM_GOAL}\" --json` as a whole process (first run of this "
        f"invocation; then median of {results['args']['cold_repeat']}), and the same goal "
        f"through the loaded KB (median of {results['args']['warm_repeat']})")
    for r in rows:
        c = r.get("cold", {})
        for run in [c.get("first", {})] + c.get("runs", []):
            if run.get("error"):
                lines.append(f"  {r['label']}: cold query failed after {run['wall_s']:.1f} s: "
                             f"{run['error']}")
                break
        again = r.get("cold_retry")
        if again:
            lines.append(f"  {r['label']}: timed again after the measurements (caches built "
                         f"by them): first {fmt(get(again, 'first', 'wall_s'), 2)} s"
                         + (" (failed)" if get(again, "first", "error", default="") else "")
                         + f", median {fmt(again['wall_s'], 2)} s")
        for part in ("first", "kb"):
            x = r.get(part) or {}
            if x.get("isolated_error"):
                what = "first load" if part == "first" else "new process"
                lines.append(f"  {r['label']}: {what}: the isolated load failed after "
                             f"{fmt(x.get('isolated_failed_after_s'), 1)} s "
                             f"({x['isolated_error']}); measured in-process instead")
    lines.append("")

    def paper_rows(r):
        n, out = r["n"], []
        for q, v in r["kb"]["paper"].items():
            out.append([r["label"] + mode_note(r["kb"]), fmt(n, 0), q,
                        f"{v['answers']:,}" if v["answers"] >= 0 else "failed",
                        fmt(v["prolog"]["wall_ms"]), fmt(v["prolog"]["cpu_ms"]),
                        fmt(v["python"]["wall_ms"]), fmt(v["python"]["cpu_ms"]),
                        fmt(v["python"]["wall_ms"] / v["prolog"]["wall_ms"], 2),
                        ratio(v["python"]["wall_ms"], GOALS["paper_ms_at_80"]) if n == 80
                        else fmt(v["python"]["wall_ms"] / n, 2) + " ms/ep"])
        return out
    add(["store", "episodes", "query", "answers", "prolog ms", "CPU ms", "python ms", "CPU ms",
         "python/prolog", "vs 100 ms at 80"], paper_rows,
        f"6. the paper's queries, median of {results['args']['repeat']} full runs (CPU: this "
        "process + the worker); prolog: aggregate_all(count, ...) inside Prolog; python: the "
        "answers as Python objects")
    for r in rows:
        for q, v in r.get("kb", {}).get("paper", {}).items():
            if v.get("error"):
                lines.append(f"  {r['label']} {q}: {v['error']}")

    # isolation
    iso_rows = [r for r in rows if r.get("kb", {}).get("isolation")]
    for r in iso_rows:
        iso = r["kb"]["isolation"]
        t = [[q, fmt(v["isolated_ms"]), fmt(v["inprocess_ms"]), fmt(v["overhead_ms"]),
              ratio(max(v["overhead_ms"], 0.0), GOALS["isolation_ms"]),
              fmt(v.get("isolated_cpu_ms")), fmt(v.get("inprocess_cpu_ms")),
              fmt(v.get("overhead_cpu_ms")),
              "yes" if v["same_answers"] else "NO"] for q, v in iso["queries"].items()]
        lines.append(table(["query", "isolated ms", "in-process ms", "difference ms",
                            "vs 20 ms", "iso CPU ms", "in-proc CPU ms", "CPU diff ms",
                            "same answers"], t,
                           f"7. issue 12, {r['label']} ({r['kb']['n']} episodes): worker vs "
                           f"in-process, median of {results['args']['iso_repeat']} "
                           "interleaved runs (wall; CPU = this process + the worker)"))
        rs = iso["restart_s"]
        lines.append(f"killed worker (SIGKILL) back serving {WARM_GOAL}: "
                     + ", ".join(f"{x:.2f}" for x in rs) + f" s; max {max(rs):.2f} s "
                     f"({ratio(max(rs), GOALS['restart_s'])} against 2 s)")
        lines.append("")

    # growth
    syn = [r for r in rows if r["synthetic"]]
    s = series(syn)
    if len(syn) >= 2:
        keys = [("index_ms_ep_tl", "index, timelines (ms/ep)"),
                ("index_ms_ep_cpu", "index CPU with cache (ms/ep)"),
                ("cache_s", "index, facts cache (s)"), ("load_s", "load, no cache (s)"),
                ("load_new_s", "load, cached (s)"),
                ("rss_mb_ep", "RSS (MB/ep)"), ("cold_s", "cold query (s)"),
                ("warm_ms", "warm query (ms)"), ("III-C", "III-C (ms)"),
                ("III-D", "III-D (ms)"), ("IV-A", "IV-A (ms)")]
        t = []
        for k, label in keys:
            ys = s[k]
            per = k in ("index_ms_ep_tl", "index_ms_ep_cpu", "rss_mb_ep")
            exps = [exponent(s["n"][i], (ys[i] * s["n"][i] if per else ys[i]),
                             s["n"][i + 1], (ys[i + 1] * s["n"][i + 1] if per else ys[i + 1]))
                    for i in range(len(ys) - 1)]
            known = [e for e in exps if e is not None]
            verdict_ = "yes" if all(e <= 1.1 for e in known) else "NO"
            if len(known) < len(exps):
                verdict_ = (verdict_ + " (part not measured)") if known else "not measured"
            t.append([label] + [fmt(y, 3 if y < 1 else 1) for y in ys]
                     + [", ".join(fmt(e, 2) for e in exps), verdict_])
        lines.append(table(["quantity"] + [f"{n:,} ep" for n in s["n"]]
                           + ["growth exponent", "linear or better"], t,
                           "8. growth over the synthetic sizes: exponent b of total cost "
                           "~ n^b between neighbouring sizes (1 = linear; <= 1.1 passes)"))
        lines.append("")

    # goals
    lines.append("goals (issue 13, issue 12):")
    for goal in goal_lines(rows):
        lines.append("  " + goal)
    return "\n".join(lines), markdown(results)


def get(d, *path, default=float("nan")):
    """d[path[0]][path[1]]... or ``default`` where a step is missing (a failed measurement)."""
    for p in path:
        if not isinstance(d, dict) or d.get(p) is None:
            return default
        d = d[p]
    return d


def verdict(x: float, goal: float) -> str:
    if isinstance(x, float) and math.isnan(x):
        return "NOT MEASURED (failed)"
    return "met" if x <= goal else "MISSED"


def goal_lines(rows: list[dict]) -> list[str]:
    out = [f"(times: {'CPU' if CLOCK == 'cpu' else 'wall clock'}; --clock)"]
    nan = float("nan")
    by_n = {r["n"]: r for r in rows if r["synthetic"]}
    for part, what in (("kb", "a new process on the cached store"),
                       ("first", "loaded without the store's cache")):
        rss = [get(r, part, "rss_mb_per_ep", "total") for r in rows]
        worst = max((x for x in rss if not math.isnan(x)), default=nan)
        failed = [r["label"] for r, x in zip(rows, rss, strict=True) if math.isnan(x)]
        out.append(f"memory <= 1 MB/episode, {what}: worst {fmt(worst, 3)} MB/ep -> "
                   f"{verdict(worst, 1.0)}" + (f" (not measured: {', '.join(failed)})"
                                               if failed else ""))
    if 1000 in by_n:
        c = get(by_n[1000], "cold", clk("wall_s"))
        c1 = get(by_n[1000], "cold", "first", clk("wall_s"))
        out.append(f"cold taskgames query over 1,000 <= 3 s: {fmt(c, 2)} s -> "
                   f"{verdict(c, 3.0)} (first run {fmt(c1, 2)} s)")
    ws = [get(r, "kb", "warm", clk("wall_ms")) for r in rows]
    w = max((x for x in ws if not math.isnan(x)), default=nan)
    out.append(f"warm <= 200 ms: worst {fmt(w, 1)} ms -> {verdict(w, 200.0)}")
    if 80 in by_n:
        r = by_n[80]
        ld = get(r, "first", "load1", "wall_s")
        lc = get(r, "kb", "load", clk("wall_s"))
        out.append(f"80: load after indexing <= 1 s: a new process on the cached store "
                   f"{fmt(lc, 2)} s -> {verdict(lc, 1.0)}; without the store's cache "
                   f"(builds it) {fmt(ld, 2)} s wall "
                   f"({fmt(get(r, 'first', 'load1', 'cpu_s'), 2)} s CPU) -> {verdict(ld, 1.0)}")
        for q in ("III-C", "III-D", "IV-A"):
            x = get(r, "kb", "paper", q, "python", clk("wall_ms"))
            out.append(f"80: {q} with answers in Python <= 100 ms: {fmt(x, 1)} ms -> "
                       f"{verdict(x, 100.0)}")
        iso = get(r, "kb", "isolation", default={})
        if iso:
            o = max(v["overhead_ms"] for k, v in iso["queries"].items() if k != "timeline")
            oc = max(v["overhead_cpu_ms"] for k, v in iso["queries"].items() if k != "timeline")
            out.append(f"80: warm worker adds <= 20 ms: worst {o:.1f} ms wall ({oc:.1f} ms "
                       f"CPU) -> {verdict(o, 20.0)}")
            rs = iso["restart_s_max"]
            out.append(f"80: killed worker back within 2 s: {rs:.2f} s -> {verdict(rs, 2.0)}")
    if 10000 in by_n:
        r = by_n[10000]
        paper = get(r, "kb", "paper", default={})
        ok = len(paper) == 3 and all("error" not in v["python"] for v in paper.values())
        why = [f"{q}: {v['error'][:120]}" for q, v in paper.items() if v.get("error")]
        out.append("10,000 load and answer the paper's queries on this machine: "
                   + ("met" if ok else "MISSED") + mode_note(get(r, "kb", default={}))
                   + (f" ({row_error(r)})" if row_error(r) else "")
                   + (f" ({'; '.join(why)})" if why else ""))
    else:
        out.append("10,000 episodes: not run (--sizes ... 10000)")
    s = series([r for r in rows if r["synthetic"]])
    if len(s["n"]) >= 2:
        bad, unknown = [], []
        for k in ("index_ms_ep_tl", "index_ms_ep_cpu", "cache_s", "load_s", "load_new_s",
                  "rss_mb_ep", "cold_s", "warm_ms", "III-C", "III-D", "IV-A"):
            per = k in ("index_ms_ep_tl", "index_ms_ep_cpu", "rss_mb_ep")
            for i in range(len(s["n"]) - 1):
                n1, n2 = s["n"][i], s["n"][i + 1]
                y1, y2 = s[k][i], s[k][i + 1]
                e = exponent(n1, y1 * n1 if per else y1, n2, y2 * n2 if per else y2)
                if e is None:
                    unknown.append(f"{k} {n1:,}->{n2:,}")
                elif e > 1.1:
                    bad.append(f"{k} {n1:,}->{n2:,} (b={e:.2f})")
        out.append("growth linear or better (b <= 1.1 between neighbouring sizes): "
                   + ("met" if not bad else "MISSED: " + "; ".join(bad))
                   + (f"; not measured: {', '.join(unknown)}" if unknown else ""))
    return out


def markdown(results: dict) -> str:
    rows = results["rows"]
    g = results["git"]
    u = " CPU" if CLOCK == "cpu" else ""
    hdr = ["episodes", "`taskgames index` ms/ep wall (CPU)", f"load{u} s (no cache / cached)",
           "RSS MB/ep (no cache / cached)",
           f"cold query{u} s (1st / median)", f"warm{u} ms", f"III-C{u} ms", f"III-D{u} ms",
           f"IV-A{u} ms"]
    t = []

    def f2(x, d=2):
        return "failed" if isinstance(x, float) and math.isnan(x) else f"{x:,.{d}f}"
    for r in rows:
        idx, n = r["index"]["measured"], r["n"]
        ip = (f"{1e3 * idx['wall_s'] / idx['built']:.0f} ({1e3 * idx['cpu_s'] / idx['built']:.0f})"
              if idx and idx["built"] > 0 else "-")
        label = (f"{n:,}" if r["synthetic"] else f"{n:,} (real store)") \
            + mode_note(get(r, "kb", default={})) + (" †" if r.get("merged_from") else "")
        rss = (f"{f2(get(r, 'first', 'rss_mb_per_ep', 'total'))} / "
               f"{f2(get(r, 'kb', 'rss_mb_per_ep', 'total'))}")
        t.append([label, ip,
                  f"{f2(get(r, 'first', 'load1', clk('wall_s')))}"
                  + (" (in-process)" if get(r, "first", "mode", default="") else "") + " / "
                  f"{f2(get(r, 'kb', 'load', clk('wall_s')))}",
                  rss, f"{f2(get(r, 'cold', 'first', clk('wall_s')))}"
                  + (" (failed)" if get(r, "cold", "first", "error", default="") else "")
                  + (f" / {f2(get(r, 'cold_retry', clk('wall_s')))} (again, caches built)"
                     if r.get("cold_retry") else f" / {f2(get(r, 'cold', clk('wall_s')))}"),
                  f2(get(r, "kb", "warm", clk("wall_ms")), 1)]
                 + [f"{f2(get(r, 'kb', 'paper', k, 'prolog', clk('wall_ms')), 0)} / "
                    f"{f2(get(r, 'kb', 'paper', k, 'python', clk('wall_ms')), 0)}"
                    for k in ("III-C", "III-D", "IV-A")])
    out = [md_table(hdr, t), "",
           f"Paper queries: inside Prolog (count only) / answers in Python, median of "
           f"{results['args']['repeat']} full runs; times are "
           + ("CPU (this process + the worker; children that ended for loads and the cold "
              "query)" if CLOCK == "cpu" else "wall clock")
           + f". Measured at {g['commit'][:12]}"
           + (" with uncommitted changes in " + ", ".join(g["src_dirty"]) if g["src_dirty"]
              else "") + f" on {results['machine']} (load average "
           f"{results['loadavg_start'][0]:.1f} at the start); `benchmarks/kb_scale.py`."
           + _speed_note(results)]
    merged = {(r["merged_from"]["commit"][:12], r["merged_from"]["date"]) for r in rows
              if r.get("merged_from")}
    if merged:
        out[-1] += " † from an earlier run: " + ", ".join(
            f"{c} on {d}" for c, d in sorted(merged)) + "."
    fails = [f"- {r['label']}: {row_error(r)}" for r in rows if row_error(r)]
    fails += [f"- {r['label']} {q}: {v['error']}" for r in rows
              for q, v in get(r, "kb", "paper", default={}).items() if v.get("error")]
    if fails:
        out += ["", "Failures:", *fails]
    iso = [r for r in rows if get(r, "kb", "isolation", default=None)]
    if iso:
        i = iso[0]["kb"]["isolation"]
        t = [[q, f"{v['isolated_ms']:.1f}", f"{v['inprocess_ms']:.1f}",
              f"{v['overhead_ms']:+.1f}", f"{v['overhead_cpu_ms']:+.1f}"]
             for q, v in i["queries"].items()]
        out += ["", md_table([f"query ({iso[0]['n']} episodes)", "isolated worker ms",
                              "in-process ms", "difference ms", "CPU difference ms"], t), "",
                f"A killed worker (SIGKILL) serves `{WARM_GOAL}` again after "
                + ", ".join(f"{x:.2f}" for x in i["restart_s"]) + " s."]
    return "\n".join(out)


def plot(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    syn = [r for r in results["rows"] if r["synthetic"]]
    real = [r for r in results["rows"] if not r["synthetic"]]
    s, sr = series(syn), series(real)
    fig, ax = plt.subplots(2, 2, figsize=(10, 7.5))

    def panel(a, keys, title, ylabel, goal=None, goal_label=None):
        for k, label, style in keys:
            a.plot(s["n"], s[k], style, label=label)
            if sr["n"]:
                a.plot(sr["n"], sr[k], style[0] + "*", markersize=11, alpha=0.6)
        if goal is not None:
            a.axhline(goal, color="grey", ls=":", lw=1)
            a.text(min(s["n"]), goal, " " + goal_label,
                   va="bottom", fontsize=8, color="grey")
        a.set_xscale("log")
        a.set_yscale("log")
        a.set_title(title, fontsize=10)
        a.set_xlabel("episodes")
        a.set_ylabel(ylabel)
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8)

    panel(ax[0, 0], [("load_s", "no cache (builds it)", "bo-"),
                     ("load2_s", "again, same process", "co--"),
                     ("load_new_s", "new process, cached store", "go:")],
          f"KnowledgeBase.from_store after indexing ({CLOCK})", "s", 1.0, "1 s at 80")
    panel(ax[0, 1], [("rss_mb_ep_first", "loaded without the cache", "bo-"),
                     ("rss_mb_ep_new", "new process, cached store", "go--")],
          "resident memory of the loaded KB per episode (caller + worker)", "MB / episode",
          1.0, "goal 1 MB")
    panel(ax[1, 0], [("cold_s", "cold `taskgames query` (process)", "ro-"),
                     ("cold_first_s", "first cold run", "mo--")],
          f"cold query, whole process ({CLOCK})", "s", 3.0, "3 s at 1,000")
    panel(ax[1, 1], [("warm_ms", "warm timeline(TL)", "ko-"), ("III-C", "III-C", "bo-"),
                     ("III-D", "III-D", "go-"), ("IV-A", "IV-A", "ro-")],
          f"queries through a loaded KB (answers in Python; {CLOCK})", "ms", 100.0,
          "100 ms at 80")
    g = results["git"]
    fig.suptitle(f"knowledge base scale (benchmarks/kb_scale.py, {g['commit'][:10]}"
                 + ("+dirty" if g["src_dirty"] else "") + "; stars: real store)", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    print(f"plot: {path}")


# --- main ---------------------------------------------------------------------------------
_PL_WORK = "(between(1, 5000000, X), _ is X mod 7, fail ; halt)"


def machine_speed() -> dict:
    """CPU seconds of two fixed workloads, so that runs on a machine whose speed drifts (a
    shared 2-core VM) can be read side by side: 10 million additions in Python, and a
    SWI-Prolog failure-driven loop of 5 million steps.
    """
    t0 = time.process_time()
    acc = 0
    for i in range(10_000_000):
        acc += i
    py = time.process_time() - t0
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(["swipl", "-q", "-g", _PL_WORK], check=True, capture_output=True)
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    pl = (r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime)
    return {"python_10M_adds_cpu_s": round(py, 3), "prolog_5M_steps_cpu_s": round(pl, 3)}


def _speed_note(results: dict) -> str:
    a, b = results.get("speed_start"), results.get("speed_end")
    if not a:
        return ""

    def span(k: str) -> str:
        return f"{a[k]:.2f}" + (f" / {b[k]:.2f}" if b else "")

    return (f" Machine speed at the start{' / end' if b else ''}: 10 million additions in "
            f"Python {span('python_10M_adds_cpu_s')} s CPU, 5 million steps of a SWI-Prolog "
            f"loop {span('prolog_5M_steps_cpu_s')} s.")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[80, 1000])
    ap.add_argument("--pool", type=int, default=80, help="distinct synthetic episodes")
    ap.add_argument("--particles", type=int, default=200)
    ap.add_argument("--rate", type=float, default=100.0, help="logged steps per second")
    ap.add_argument("--root", default="/tmp/kbscale", help="where the stores are made")
    ap.add_argument("--reuse", action="store_true", help="reuse the pool and stores if there")
    ap.add_argument("--reindex", action="store_true",
                    help="`taskgames index --force` every store (measure indexing again)")
    ap.add_argument("--store", action="append", default=[],
                    help="also measure this real store (repeatable; default out/episodes "
                         "when present)")
    ap.add_argument("--keep-cache", action="store_true",
                    help=f"keep the synthetic stores' {CACHE}/ (by default removed before the "
                         "first cold query, so that it starts from the indexes alone)")
    ap.add_argument("--no-real", action="store_true", help="do not add out/episodes")
    ap.add_argument("--repeat", type=int, default=5, help="runs per paper query")
    ap.add_argument("--warm-repeat", type=int, default=10)
    ap.add_argument("--cold-repeat", type=int, default=3)
    ap.add_argument("--iso-repeat", type=int, default=11,
                    help="interleaved runs per query, isolated vs in-process")
    ap.add_argument("--kills", type=int, default=3, help="worker kills timed (issue 12)")
    ap.add_argument("--no-isolation", action="store_true",
                    help="skip issue 12's row (measured at the smallest size otherwise)")
    ap.add_argument("--timeout", type=float, default=120.0, help="per query (s)")
    ap.add_argument("--json-out", default=None, help="default ROOT/results.json")
    ap.add_argument("--md-out", default=None, help="default ROOT/results.md")
    ap.add_argument("--plot", default=str(REPO / "docs" / "img" / "kb_scale.png"))
    ap.add_argument("--code", metavar="REV",
                    help="measure a commit (git archive REV src under ROOT) instead of the "
                         "working tree, e.g. --code HEAD while src/ is being edited")
    ap.add_argument("--merge", metavar="JSON", action="append", default=[],
                    help="add the rows of an earlier results JSON for stores not measured in "
                         "this run (e.g. a slow 10,000 row); marked as merged, with its commit")
    ap.add_argument("--report", metavar="JSON",
                    help="only print the tables, markdown and plot of a results JSON")
    ap.add_argument("--clock", choices=("cpu", "wall"), default="cpu",
                    help="times of the markdown, growth table, goals and plot (default cpu)")
    ap.add_argument("--_measure", help=argparse.SUPPRESS)
    ap.add_argument("--_out", help=argparse.SUPPRESS)
    ap.add_argument("--_isolation", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--_first", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--_clear", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    global CLOCK
    CLOCK = args.clock

    if args._measure:
        res: dict = {}
        try:
            if args._first:
                measure_first_load(args._measure, args._clear, res)
            else:
                measure_store(args._measure, args._isolation, args, res)
        except (Exception, SystemExit) as exc:  # noqa: BLE001 (reported in the row)
            res["error"] = f"{type(exc).__name__}: {exc}"
            print(f"  {res['error']}", file=sys.stderr, flush=True)
        Path(args._out).write_text(json.dumps(res))
        raise SystemExit(1 if "error" in res else 0)

    if args.report:
        text, md = report(json.loads(Path(args.report).read_text()))
        print(text + "\n\n" + md)
        if args.md_out:
            Path(args.md_out).write_text(md + "\n")
        if args.plot:
            plot(json.loads(Path(args.report).read_text()), Path(args.plot))
        return
    root = Path(args.root)
    root.mkdir(parents=True, exist_ok=True)
    if args.code and not os.environ.get("KBSCALE_CODE"):
        use_snapshot(args.code, root)
    import taskgames

    print(f"taskgames from {Path(taskgames.__file__).parent}")
    free = shutil.disk_usage(root).free
    need = sum(n * 0.25 * MB for n in args.sizes) + args.pool * 1.0 * MB
    print(f"disk: {free / 2**30:.1f} GiB free at {root}, about {need / 2**30:.1f} GiB needed")
    if free - need < 5 * 2**30:
        raise SystemExit("not enough free disk (keeping 5 GiB spare)")
    g = git_info()
    t_start = time.perf_counter()
    results = {
        "git": g, "date": _dt.datetime.now().isoformat(timespec="seconds"),
        "machine": f"{os.cpu_count()} cores, "
                   f"{os.sysconf('SC_PAGE_SIZE') * os.sysconf('SC_PHYS_PAGES') / 2**30:.0f} GiB",
        "loadavg_start": os.getloadavg(), "speed_start": machine_speed(),
        "args": {k: v for k, v in vars(args).items() if not k.startswith("_")},
        "method": (f"synthetic: {args.pool} distinct episodes ({args.particles} particles, 10 s "
                   f"at {args.rate:g} Hz); larger stores are copies whose tables are hard links "
                   "to the pool's and whose meta.json has a new episode_id (each indexed for "
                   "real by `taskgames index`)"),
        "goals": GOALS, "rows": []}
    print(f"git {g['commit'][:12]}" + (f" + uncommitted {g['src_dirty']}" if g["src_dirty"]
                                       else "") + f"; load average {results['loadavg_start']}")

    pool = build_pool(root, args.pool, args.particles, args.rate, args.reuse)
    targets = [(f"synthetic {n:,}", make_store(root, pool, n, args.reuse), True)
               for n in sorted(set(args.sizes))]
    reals = list(args.store)
    if not reals and not args.no_real and (REPO / "out" / "episodes").is_dir():
        reals.append(str(REPO / "out" / "episodes"))
    targets += [(f"real {p}", Path(p), False) for p in reals]
    smallest = min(args.sizes)

    for label, store, synthetic in targets:
        print(f"\n== {label}: {store}", flush=True)
        row: dict = {"label": label, "store": str(store), "synthetic": synthetic,
                     "loadavg": os.getloadavg(), "n": None}
        mine = root.resolve() in store.resolve().parents
        # A store of ours indexed by someone else (e.g. `taskgames collect`, or a
        # `taskgames index` run since we timed it) is indexed again with --force, so that its
        # row has an index time of this code.
        never = mine and index_record(store) is None
        # Caches are removed only from stores under --root (made by this script), before
        # indexing: `taskgames index` (re)builds what it builds, and is timed doing it.
        clear = not args.keep_cache and mine
        if clear and (store / CACHE).exists():
            shutil.rmtree(store / CACHE)
        row["cache_cleared"] = clear
        row["index"] = run_index(store, args.reindex or never)
        idx = row["index"]["measured"]
        print(f"index: {row['index']['now']['stdout']}"
              + (f" (measured: {idx['wall_s']:.1f} s wall, {idx['cpu_s']:.1f} s CPU for "
                 f"{idx['built']})" if idx else ""), flush=True)
        n = row["n"] = row["index"]["now"]["built"] + row["index"]["now"]["reused"]
        row["cold"] = cold_queries(store, n, args.cold_repeat, args.timeout)
        row["disk"] = disk_usage(store, pool if synthetic else None)
        print(f"cold: first {row['cold']['first']['wall_s']:.2f} s, median "
              f"{row['cold']['wall_s']:.2f} s", flush=True)
        row["first"] = measure_in_subprocess(store, False, args, first=True, clear=clear)
        f = row["first"]
        if "load2" in f:
            print(f"first load {f['load1']['wall_s']:.2f} s, "
                  f"{f['rss_mb_per_ep']['total']:.3f} MB/ep; second "
                  f"{f['load2']['wall_s']:.2f} s{mode_note(f)}", flush=True)
        row["kb"] = measure_in_subprocess(store, synthetic and n == smallest
                                          and not args.no_isolation, args)
        m = row["kb"]
        if "warm" in m:
            print(f"new process: load {m['load']['wall_s']:.2f} s, "
                  f"{m['rss_mb_per_ep']['total']:.3f} MB/ep, warm "
                  f"{m['warm']['wall_ms']:.1f} ms{mode_note(m)}", flush=True)
        if row["cold"]["first"].get("error"):
            # The measurements may have built the caches the cold query lacked (e.g. the
            # in-process fallback compiles the facts): time the cold query again.
            print("cold query again, after the measurements:", flush=True)
            row["cold_retry"] = cold_queries(store, n, args.cold_repeat, args.timeout)
            print(f"cold (retry): first {row['cold_retry']['first']['wall_s']:.2f} s, median "
                  f"{row['cold_retry']['wall_s']:.2f} s", flush=True)
        results["rows"].append(row)
        # partial results survive a later failure
        Path(args.json_out or root / "results.json").write_text(json.dumps(results, indent=1))

    have = {r["store"] for r in results["rows"]}
    for f in args.merge:
        old = json.loads(Path(f).read_text())
        for r in old["rows"]:
            if r["store"] in have:
                continue
            r["merged_from"] = {"file": str(f), "commit": old["git"]["commit"],
                                "date": old["date"]}
            if old["git"]["commit"] != g["commit"] or old["git"]["src_dirty"]:
                print(f"note: {r['label']} merged from {f}, measured at "
                      f"{old['git']['commit'][:12]}"
                      + (" with uncommitted changes" if old["git"]["src_dirty"] else "")
                      + f", not {g['commit'][:12]}")
            results["rows"].append(r)
            have.add(r["store"])
    results["rows"].sort(key=lambda r: (not r["synthetic"], r["n"] or 0))
    results["seconds"] = time.perf_counter() - t_start
    results["speed_end"] = machine_speed()
    text, md = report(results)
    print("\n" + text)
    print(f"\nwhole run {results['seconds']:.0f} s")
    jp = Path(args.json_out or root / "results.json")
    jp.write_text(json.dumps(results, indent=1))
    mp = Path(args.md_out or root / "results.md")
    mp.write_text(md + "\n")
    (root / "results.txt").write_text(text + "\n")
    print(f"json: {jp}\nmarkdown: {mp}")
    if args.plot:
        plot(results, Path(args.plot))


if __name__ == "__main__":
    main()
