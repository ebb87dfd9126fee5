#!/usr/bin/python3
"""speechface's mouth cues beside Rhubarb Lip Sync's, scored against phone labels (bench/cues/run.sh).

On the labelled English fixtures (../shared/data/fixtures: hprc's two labelled utterances, mocha's
fsew0_001, xrmb's jw11_tp005), every 10 ms frame inside a labelled phone is scored: a cue's shape is
right when Rhubarb's own rules allow it for that phone (its animation-rules.cpp: e.g. AA -> D, IY -> B,
UW -> F, P/B/M -> A, S/Z/SH -> B or F; a diphthong allows both of its parts; a stop its occlusion's
shapes). Silence labels want X. Printed: per utterance and overall, the share of speech frames right,
of silence frames right, and two baselines: chance (a uniformly drawn shape of A-F, X) and the best
single shape for every speech frame. Both systems work from the audio alone (Rhubarb without its
optional dialog text).

usage: score.py SPEECHFACE_CLI DATA_DIR [--fps 24]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
LETTERS = "ABCDEFX"  # what speechface sends (Rhubarb also has G and H)

# Rhubarb's shape sets per ARPAbet phone (animation-rules.cpp), silence as X.
ANY, ANY_OPEN = set("ABCDEFGHX"), set("BCDEFGH")
RULES = {
    "AO": {"E"}, "AA": {"D"}, "IY": {"B"}, "UW": {"F"}, "EH": {"C"}, "IH": {"B"}, "UH": {"F"}, "AH": {"C", "D"},
    "SCHWA": {"B", "C"}, "AE": {"C"}, "EY": {"C", "B"}, "AY": {"C", "D", "B"}, "OW": {"E", "F"}, "AW": {"C", "D", "E"},
    "OY": {"E", "B"}, "ER": {"E", "B", "C"},
    "P": {"A"}, "B": {"A"}, "T": {"B", "F"}, "D": {"B", "F"}, "K": {"B", "C", "E", "F", "H"}, "G": {"B", "C", "E", "F", "H"},
    "CH": {"B", "F"}, "JH": {"B", "F"}, "F": {"G"}, "V": {"G"}, "TH": {"B", "F"}, "DH": {"B", "F"}, "S": {"B", "F"},
    "Z": {"B", "F"}, "SH": {"B", "F"}, "ZH": {"B", "F"}, "HH": ANY, "M": {"A"}, "N": {"B", "C", "F", "H"},
    "NG": {"B", "C", "E", "F"}, "L": {"B", "E", "F", "H"}, "R": {"B", "E", "F"}, "Y": {"B", "C", "F"}, "W": {"F"},
}
SILENCE = {"SIL", "SP", "PAU", "BREATH", "H#", "#"}
# MOCHA-TIMIT's symbols (and xrmb's "a" of "sa": the open back vowel) to ARPAbet
MOCHA = {"i": "IH", "ii": "IY", "e": "EH", "a": "AE", "aa": "AA", "o": "AA", "oo": "AO", "u": "UH", "uu": "UW", "uh": "AH",
         "@": "SCHWA", "@@": "ER", "ei": "EY", "ai": "AY", "oi": "OY", "@u": "OW", "au": "AW", "i@": "IH", "e@": "EH", "u@": "UH",
         "h": "HH", "y": "Y"}
UTTERANCES = [  # (set, utterance, symbol map)
    ("hprc", "F01_B01_S01_R01_N", None), ("hprc", "M01_B01_S01_R01_N", None),
    ("mocha", "fsew0_001", MOCHA), ("xrmb", "jw11_tp005", {"a": "AA"}),
]


def phone_key(label, table):
    if label.lower() in {s.lower() for s in SILENCE}:
        return "SIL"
    if table is not None and label in table:
        return table[label]
    return label.rstrip("012").upper()


def shape_at(cues, t):
    for s, e, v in cues:
        if s <= t < e:
            return v
    return cues[-1][2] if cues and t >= cues[-1][1] else "X"


def speechface_cues(cli, wav, fps):
    out = subprocess.run([cli, "cues", "--audio", wav, "--format", "json", "--fps", str(fps)], check=True,
                         stdout=subprocess.PIPE, stderr=subprocess.DEVNULL).stdout
    return [(c["start"], c["end"], c["value"]) for c in json.loads(out)["mouthCues"]]


def rhubarb_cues(wav, tmp):
    pcm = os.path.join(tmp, "in.s16")
    subprocess.run(["sox", wav, "-r", "16000", "-b", "16", "-c", "1", "-e", "signed-integer", "-t", "raw", pcm], check=True, stderr=subprocess.DEVNULL)
    out = subprocess.run(["node", os.path.join(HERE, "rhubarb.mjs"), pcm], check=True, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                         cwd=HERE).stdout
    cues = json.loads(out)
    # Rhubarb's list may hold a zero-length or overlapping cue at an edge: the later cue wins
    return sorted(((c["start"], c["end"], c["value"]) for c in cues), key=lambda c: (c[0], -c[1]))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("cli"); ap.add_argument("data"); ap.add_argument("--fps", type=float, default=24)
    a = ap.parse_args()
    fx = os.path.join(a.data, "fixtures")
    tmp = tempfile.mkdtemp(prefix="sf-cues-")
    rows, totals = [], {"speechface": [0, 0, 0, 0], "rhubarb": [0, 0, 0, 0]}
    chance_num = chance_den = 0
    by_letter = {L: [0, 0] for L in LETTERS}
    for corpus, utt, table in UTTERANCES:
        wav = os.path.join(fx, corpus, "audio", utt + ".wav")
        lab = os.path.join(fx, corpus, "labels", utt + ".lab")
        labels = [(float(s), float(e), phone_key(p, table)) for s, e, p in (l.split()[:3] for l in open(lab) if l.strip())]
        unknown = {p for _, _, p in labels if p != "SIL" and p not in RULES}
        if unknown:
            sys.exit("score: %s: labels without a rule: %s" % (utt, sorted(unknown)))
        systems = {"speechface": speechface_cues(a.cli, wav, a.fps), "rhubarb": rhubarb_cues(wav, tmp)}
        row = [corpus + "/" + utt]
        for name, cues in systems.items():
            sp_ok = sp_n = si_ok = si_n = 0
            for s, e, p in labels:
                t = s + 0.005
                while t < e:
                    v = shape_at(cues, t)
                    if p == "SIL":
                        si_n += 1; si_ok += v == "X"
                    else:
                        sp_n += 1; sp_ok += v in RULES[p]
                        if name == "speechface":
                            chance_num += len(RULES[p] & set(LETTERS)); chance_den += len(LETTERS)
                            for L in LETTERS:
                                by_letter[L][0] += L in RULES[p]; by_letter[L][1] += 1
                    t += 0.01
            for i, x in enumerate((sp_ok, sp_n, si_ok, si_n)):
                totals[name][i] += x
            row += ["%.1f %% of %d" % (100.0 * sp_ok / max(1, sp_n), sp_n), "%.1f %% of %d" % (100.0 * si_ok / max(1, si_n), si_n)]
        rows.append(row)
    head = ["utterance", "speechface speech", "speechface silence", "Rhubarb speech", "Rhubarb silence"]
    print("Mouth cues against the labels' phones by Rhubarb's phone-to-shape rules (10 ms frames; cues held %g fps)" % a.fps)
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows:
        print("| " + " | ".join(r) + " |")
    tot = ["all"]
    for name in ("speechface", "rhubarb"):
        ok, n, sok, sn = totals[name]
        tot += ["%.1f %% of %d" % (100.0 * ok / n, n), "%.1f %% of %d" % (100.0 * sok / sn, sn)]
    print("| " + " | ".join(tot) + " |")
    best = max(LETTERS, key=lambda L: by_letter[L][0])
    print("baselines on the speech frames: chance (a uniform shape of %s) %.1f %%; always %s %.1f %%"
          % (LETTERS, 100.0 * chance_num / chance_den, best, 100.0 * by_letter[best][0] / by_letter[best][1]))


if __name__ == "__main__":
    main()
