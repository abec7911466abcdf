#!/usr/bin/env python3
"""A CityJSONSeq tile of real buildings for `proxybuild bench --batch`: the features of a
.city.jsonl repeated N times, every city object id given a `-rK` suffix (its parents' and
children's references too), the header kept. Real shells at tile scale from a fixture of a few.

    tools/repeat_seq.py ../shared/data/cityjson/denhaag_random_5.city.jsonl 100 > /tmp/tile.city.jsonl
"""
import json
import sys


def renamed(feature, suffix):
    text = json.dumps(feature)
    for key in feature["CityObjects"]:
        text = text.replace(json.dumps(key), json.dumps(key + suffix))
    return json.loads(text)


def main():
    if len(sys.argv) != 3:
        sys.exit("usage: repeat_seq.py INPUT.city.jsonl TIMES > OUTPUT.city.jsonl")
    lines = [l for l in open(sys.argv[1], encoding="utf-8").read().splitlines() if l.strip()]
    header, features = lines[0], [json.loads(l) for l in lines[1:]]
    out = sys.stdout
    out.write(header + "\n")
    for r in range(int(sys.argv[2])):
        for f in features:
            out.write(json.dumps(renamed(f, f"-r{r}")) + "\n")


if __name__ == "__main__":
    main()
