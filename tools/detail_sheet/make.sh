#!/bin/bash
# The same shell (examples/timber_house.obj) in six styles at three levels of detail: GLBs,
# renders, and the two picture sheets of docs/pictures/detail/ (composed by sheet.mjs in headless
# Chromium through the viewer's playwright-core: `npm ci --prefix viewer` first).
#   tools/detail_sheet/make.sh            # builds, renders, writes both sheets
set -e
cd "$(dirname "$0")/../.."
P=${P:-./target/release/proxybuild}
W=${W:-/tmp/detail_sheet}; mkdir -p $W
render_all() {
while IFS='|' read -r key style; do
  for d in low medium high; do
    printf 'shell "%s"\nstyle "%s"\noutput "%s_%s.glb"\ndetail %s\n' "$PWD/examples/timber_house.obj" "$style" "$key" "$d" "$d" > $W/${key}_$d.proxy
    if [ -z "$NOBUILD" ]; then $P build $W/${key}_$d.proxy -o $W/${key}_$d.glb --json 2>/dev/null | python3 -c "import json,sys; d=json.load(sys.stdin); print(d['triangles'], d['ncr'], sum(s['state']=='placed' for s in d['slots']), len(d['slots']))" > $W/${key}_$d.txt; fi
    $P render $W/${key}_$d.glb -o $W/${key}_$d.png --size ${SIZE:-360x360} ${EXTRA:---view 1} >/dev/null
  done
done <<'S'
medieval|a medieval house with half-timbered walls and small arched windows
gothic|a gothic hall in limestone with pointed arched windows and tracery
victorian|a victorian terrace house in red brick with tall sash windows and shutters
bauhaus|a bauhaus block in white render with ribbon windows and a flat roof
neoclassical|a neoclassical bank in limestone with columns and a pediment
japanese|a japanese machiya with dark timber lattice and sliding doors
S
}
render_all
python3 - "$W" <<'PY'
import json,sys,glob,os
w=sys.argv[1]; t={}
for f in glob.glob(w+'/*.txt'):
    k=os.path.basename(f)[:-4]; t[k]=int(open(f).read().split()[0])
json.dump(t,open(w+'/tris.json','w'))
PY
node tools/detail_sheet/sheet.mjs "$W" docs/pictures/detail/styles_by_detail.png "The timber-house shell in six styles at three levels of detail"
NOBUILD=1 EXTRA="--view 1 --zoom 3.5" SIZE=360x300 render_all
node tools/detail_sheet/sheet.mjs "$W" docs/pictures/detail/styles_by_detail_closeup.png "Close up (render --zoom 3.5): the same facades"
