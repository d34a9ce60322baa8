"""Build the indirect-request evaluation set from the ScanNet *train* scans in ../shared/data.

Each item is a request that names a need ("I want to make some toast") in a scan where exactly one
object serves it (so the answer is defensible), or where nothing serves it (the answer is "not
found"). Requests come in two groups written by hand: ``seen`` phrasings use the words of the curated
table's cues; ``unseen`` phrasings avoid them (they measure the embedding fallback and the table's
reach honestly). Run once; the output is committed:

    python scripts/make_indirect_set.py --data ../shared/data --out src/sort3d/bench/data/indirect_requests.jsonl
"""

from __future__ import annotations

import argparse
import json
import random
from collections import Counter
from pathlib import Path

# need -> (seen requests, unseen requests); the need names are those of sort3d/data/intents.json
REQUESTS: dict[str, tuple[list[str], list[str]]] = {
    "make toast": (["I want to make some toast", "I'd like toast for breakfast", "can you help me toast some bread"],
                   ["I fancy a crunchy slice of warm bread"]),
    "heat food": (["I need to heat up my lunch", "I want to reheat the leftovers", "I'd like to make popcorn"],
                  ["my soup went lukewarm, I need it steaming again"]),
    "keep food cold": (["where do the groceries go?", "I need to keep this milk cold", "I want a cold drink"],
                       ["where should the yoghurt be kept so it does not spoil?"]),
    "cook": (["I want to cook some pasta", "I need to fry an egg", "time to cook dinner"],
             ["I'm going to make a stir fry, where do I do that?"]),
    "make coffee": (["I need a coffee", "I want to make an espresso", "I could use some caffeine"],
                    ["I need my morning brew"]),
    "drink water": (["I'm thirsty", "I want to refill my water bottle", "I need to drink water"],
                    ["my throat is parched"]),
    "wash dishes": (["I have to wash the dirty dishes", "where can I wash this mug?"],
                    ["the plates from dinner need cleaning"]),
    "wash hands": (["I need to wash my hands", "my hands are sticky", "I want to brush my teeth"],
                   ["I got paint all over my fingers"]),
    "dry hands": (["my hands are wet", "I need to dry my hands"], ["I just washed up and I'm dripping"]),
    "blow nose": (["I need to blow my nose", "I keep sneezing, I need a tissue"], ["I have a runny nose"]),
    "use the toilet": (["I need to pee", "where is the restroom?", "I need a bathroom break"],
                       ["I really have to go, where is the loo?"]),
    "wash body": (["I want to take a shower", "I need to wash my hair", "I'd like a bath"],
                  ["I'm all sweaty after my run and need to get clean"]),
    "check appearance": (["I want to check my hair", "I need to see my reflection", "I want to fix my makeup"],
                         ["does my tie look straight? I want to see"]),
    "sleep": (["I'm tired and want to sleep", "I need a nap", "I want to lie down"],
              ["I can barely keep my eyes open"]),
    "sit and relax": (["I want to relax and watch a movie", "somewhere to lounge", "I'd like to unwind"],
                      ["I want to kick back after a long day"]),
    "work": (["I need somewhere to work", "I have homework to do", "I want to study"],
             ["I need a surface to write my essay on"]),
    "use a computer": (["I need to check my emails", "I want to browse the internet", "I have to do some programming"],
                       ["I want to look something up online"]),
    "eat": (["I want to eat my lunch", "where can I have dinner?", "I need somewhere to eat"],
            ["where should I put my plate to have my meal?"]),
    "prepare food": (["I need to chop vegetables", "I want to make a sandwich"], ["I need to dice an onion"]),
    "print": (["I need to print a document", "I want to make a photocopy", "I need a hard copy of this"],
              ["I need this report on paper"]),
    "throw away rubbish": (["I need to throw away this wrapper", "where does the trash go?", "I want to get rid of this junk"],
                           ["what do I do with this banana skin?"]),
    "recycle": (["I want to recycle this bottle", "where does the recycling go?"], ["this plastic container should go somewhere green"]),
    "wash clothes": (["I have to do laundry", "I need to wash my dirty clothes"], ["my shirts stink and need a wash cycle"]),
    "dry clothes": (["my clothes are wet, I need to dry them"], ["the washing is still damp"]),
    "store clothes": (["I need to put away my clothes", "I want to hang my clothes", "I need a clean shirt"],
                      ["where do my sweaters belong?"]),
    "read": (["I want to read a novel", "I'd like something to read"], ["I'm in the mood for a good story"]),
    "more light": (["it's too dark in here", "I need more light", "I can't see, it's dark"],
                   ["it's gloomy, could you brighten the room?"]),
    "fresh air": (["I need some fresh air", "it's stuffy in here", "I want to look outside"],
                  ["the room smells, let's ventilate"]),
    "cool down": (["it's too hot in here", "I need to cool down"], ["I'm overheating, I need a breeze"]),
    "warm up": (["I'm cold", "it's freezing in here", "I need to warm my hands"], ["brr, I'm shivering"]),
    "leave the room": (["I want to leave", "how do I get out of here?", "I need to exit the room"],
                       ["show me the way to the hall"]),
    "watch tv": (["I want to watch tv", "I'd like to watch the news", "I want to watch a show"],
                 ["the football match is on, let's put it on the big screen"]),
    "know the time": (["what time is it?", "I need to check the time", "I'm running late, what time is it"],
                      ["how many minutes until noon?"]),
    "make a call": (["I need to make a phone call", "I want to call my mother"], ["I have to dial the office"]),
    "present ideas": (["I want to brainstorm with my team", "I need to draw a diagram for everyone"],
                      ["I need to sketch a plan so the whole group can see it"]),
    "play music": (["I want to play the piano", "I'd like to play some music"], ["I feel like tickling the ivories"]),
    "fire": (["there's a fire!", "I smell smoke, something is burning"], ["flames are coming out of the bin"]),
    "weigh myself": (["I want to weigh myself", "I want to know my weight"], ["have I gained a few pounds?"]),
    "vacuum": (["I need to vacuum the carpet", "the floor is dusty, I want to vacuum"], ["I want to suck up the dirt on the rug"]),
    "unclog": (["the toilet is clogged", "the toilet is blocked"], ["the loo won't flush away"]),
    "iron": (["my shirt is wrinkled", "I need to iron my shirt"], ["my trousers need pressing smooth"]),
    "exercise": (["I want to exercise", "I want to lift weights"], ["I need to build some biceps"]),
    "play guitar": (["I want to play guitar"], ["I feel like strumming a few chords"]),
    "get mail": (["I want to check my mail", "did I get any letters?"], ["has the postman been?"]),
    "go upstairs": (["I need to go upstairs", "how do I get downstairs?"], ["I want to reach the floor above"]),
    "store things": (["I need to store these boxes", "where can I put away my things?"], ["I need to tidy up this clutter"]),
    "file documents": (["I need to file these papers", "I want to store documents"], ["where do the invoices get archived?"]),
    "rest feet": (["I want to put my feet up"], ["my legs want to be propped"]),
    "carry things": (["I need to pack my things for school", "I need to carry my books"], ["I need something to take my stuff along"]),
    "travel": (["I'm going on vacation and need to pack", "I'm going on a business trip"], ["I'm flying to Paris tomorrow"]),
    "hang a coat": (["I want to hang my coat", "where do I hang my jacket?"], ["where does my overcoat go?"]),
    "wipe a spill": (["I spilled my coffee", "I need to wipe the table"], ["there's juice all over the counter"]),
    "cut paper": (["I need to cut paper", "I need to trim this photo"], ["I need a straight edge slice through this sheet"]),
    "dry hair": (["my hair is wet", "I need to dry my hair"], ["I just washed my hair and it's dripping"]),
    "soap": (["I need some soap", "where is the hand soap?"], ["I need something to lather my hands"]),
    "switch the light": (["turn the lights off", "I want to switch the light on"], ["kill the lights please"]),
    "boil water": (["I want to make tea", "I need hot water"], ["I want a cuppa"]),
    "reach high": (["I can't reach the top shelf", "I need to change a bulb on the ceiling"], ["that box is way up high, I'm too short"]),
    "charge a phone": (["my phone battery is low, I need to charge it", "I need to plug in my laptop"], ["my phone is about to die"]),
    "sweep": (["I need to sweep the floor", "there are crumbs everywhere"], ["bits of broken glass are on the floor"]),
    "put a drink down": (["where can I put my drink?", "I need to set down my cup"], ["I need somewhere for this mug"]),
}


def load_scan(path: Path) -> list[dict]:
    return json.loads(path.read_text())["objects"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", type=Path, default=Path("../shared/data"))
    ap.add_argument("--out", type=Path, default=Path("src/sort3d/bench/data/indirect_requests.jsonl"))
    ap.add_argument("--per-need", type=int, default=3)
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args()
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
    from sort3d.language.intents import load_needs
    from sort3d.scene.labels import normalize

    needs = {n.need: n for n in load_needs()}
    missing = sorted(set(REQUESTS) - set(needs))
    if missing:
        raise SystemExit(f"needs not in the table: {missing}")
    train = set((args.data / "scannet" / "scannetv2_train.txt").read_text().split())
    scans = sorted(p for p in (args.data / "scannet" / "scenes").glob("*.json") if p.stem in train)
    rng = random.Random(args.seed)
    objs_of = {p.stem: load_scan(p) for p in scans}
    items = []
    for need_name, (seen, unseen) in REQUESTS.items():
        serve = {normalize(c) for c in needs[need_name].serve}
        unique, none = [], []
        for scan, objs in objs_of.items():
            hits = [o for o in objs if normalize(o["label"]) in serve]
            if len(hits) == 1:
                unique.append((scan, hits[0]))
            elif not hits:
                none.append(scan)
        rng.shuffle(unique)
        for k, (scan, obj) in enumerate(unique[: args.per_need]):
            for group, texts in (("seen", seen), ("unseen", unseen)):
                text = texts[k % len(texts)]
                items.append({"scan_id": scan, "utterance": text, "need": need_name, "group": group,
                              "target_id": int(obj["id"]), "target_label": obj["label"], "expect": "found"})
        if none and rng.random() < 0.5:
            scan = rng.choice(none)
            items.append({"scan_id": scan, "utterance": seen[0], "need": need_name, "group": "seen",
                          "target_id": None, "target_label": None, "expect": "not_found"})
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with args.out.open("w") as fh:
        for i, it in enumerate(items):
            fh.write(json.dumps({"id": f"indirect:{i}", **it}) + "\n")
    c = Counter((it["group"], it["expect"]) for it in items)
    print(f"wrote {len(items)} items to {args.out}: {dict(c)}")


if __name__ == "__main__":
    main()
