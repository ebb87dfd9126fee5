#!/usr/bin/env python3
"""Cross-corpus check: the built-in model (Mandarin, STEM-E2VA) on the English and German fixtures.
For each utterance: `speechface synth` of its audio with the model; the synthesized lip aperture
|UL_z - LL_z| against the recorded one |UL_v - LL_v| (v = z when the set has it, else y; the
magnitude, since the sets' vertical axes point different ways), sampled at the 60 Hz frame times
(linear interpolation; missing samples left out), on speech frames (energy within 30 dB of the
utterance's loudest, from `speechface analyze`). Prints one row per set: utterances, frames, mean r.
These sets are tiny (1-3 utterances): a report, not a target to tune to.
    cross_corpus.py SPEECHFACE_CLI MODEL DATA_DIR [synth options...]"""
import csv, math, os, subprocess, sys, tempfile

cli, model, data, extra = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4:]
tmp = tempfile.mkdtemp(prefix="speechface-xc-")


def read_csv(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    head = rows[0]
    return head, [[float(v) if v not in ("", "nan", "NaN") else math.nan for v in r] for r in rows[1:] if r]


def pearson(a, b):
    n = len(a)
    ma, mb = sum(a) / n, sum(b) / n
    sab = sum((x - ma) * (y - mb) for x, y in zip(a, b))
    saa = sum((x - ma) ** 2 for x in a)
    sbb = sum((y - mb) ** 2 for y in b)
    return sab / math.sqrt(saa * sbb) if saa > 0 and sbb > 0 else math.nan


print("| set | language | utterances | speech frames | aperture r (mean) |")
print("|---|---|---|---|---|")
for name, lang in (("hprc", "English"), ("mocha", "English"), ("xrmb", "English"), ("emu", "German")):
    base = os.path.join(data, "fixtures", name)
    with open(os.path.join(base, "manifest.tsv")) as f:
        man = list(csv.DictReader(f, delimiter="\t"))
    rs, frames = [], 0
    for row in man:
        wav = os.path.join(base, row["audio"])
        out, ana = os.path.join(tmp, row["utt"] + ".csv"), os.path.join(tmp, row["utt"] + ".ana.csv")
        subprocess.run([cli, "synth", "--model", model, "--audio", wav, "--out", out] + extra, check=True, stderr=subprocess.DEVNULL)
        subprocess.run([cli, "analyze", "--audio", wav, "--out", ana], check=True, stderr=subprocess.DEVNULL)
        sh, syn = read_csv(out)
        ah, an = read_csv(ana)
        th, tr = read_csv(os.path.join(base, row["trajectory"]))
        v = "z" if "UL_z" in th else "y"
        iu, il = th.index("UL_" + v), th.index("LL_" + v)
        su, sl = sh.index("UL_z"), sh.index("LL_z")
        t_true = [r[0] for r in tr]
        e = [r[1] for r in an]
        peak = max(e)
        a_syn, a_true = [], []
        j = 0
        for n, r in enumerate(syn):
            t = r[0]
            if n >= len(e) or e[n] < peak - 30:
                continue
            while j + 1 < len(t_true) and t_true[j + 1] < t:
                j += 1
            if j + 1 >= len(t_true) or t < t_true[0]:
                continue
            f = (t - t_true[j]) / (t_true[j + 1] - t_true[j])
            x0, x1 = abs(tr[j][iu] - tr[j][il]), abs(tr[j + 1][iu] - tr[j + 1][il])
            x = x0 + f * (x1 - x0)
            if math.isnan(x):
                continue
            a_syn.append(abs(r[su] - r[sl]))
            a_true.append(x)
        if len(a_syn) > 10:
            rs.append(pearson(a_syn, a_true))
            frames += len(a_syn)
    mean = sum(rs) / len(rs) if rs else math.nan
    print(f"| {name} | {lang} | {len(rs)} | {frames} | {mean:.3f} |")
