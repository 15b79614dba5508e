#!/bin/bash
# Keep what a device call brought back, at once, before anything else (run here, from the repo
# root, with the call's files_at folder): unpacks call.sh's res.tgz into
# benchmarks/raw/incoming/<UTC time>/, joins each pack's policy pieces (with those kept from
# earlier calls) and unpacks them there too, and commits it all, so a session cut off afterwards
# loses nothing (on 2026-12-22 a whole tuned7a grid was lost that way). Sorting the steps into
# results/ folders with READMEs comes after, from there.
#   bash benchmarks/device/keep.sh /work/.device/3
set -euo pipefail
src=${1:?usage: keep.sh FILES_AT}
[ -d "$src" ] || { echo "error: $src is not a folder (pass the call's files_at)" >&2; exit 2; }
[ -d results ] || { echo "error: results/ is missing here; put it back before keeping" >&2; exit 2; }
in=benchmarks/raw/incoming
dest=$in/$(date -u +%Y-%m-%dT%H%M%SZ)
mkdir -p "$dest"
for f in "$src"/*; do
  case $f in
    */res.tgz) tar xzf "$f" -C "$dest" ;;
    *) cp "$f" "$dest"/ ;;
  esac
done
git add "$dest"
# A pack's pieces (STEP.packN.tgz.aa, .ab, ...) may come over several calls: join all kept so far.
for pack in $(ls "$dest" | sed -n 's/\.tgz\.[a-z][a-z]$//p' | sort -u); do
  pieces=$(ls "$in"/*/"$pack".tgz.?? | awk -F/ '!seen[$NF]++' | sort -t/ -k5)
  tmp=$(mktemp -d)  # a truncated archive unpacks part of a file before it fails
  if cat $pieces | tar xzf - -C "$tmp" 2>/dev/null; then
    cp -r "$tmp"/. "$dest"/
    git rm -q --cached --ignore-unmatch $pieces > /dev/null; rm -f $pieces; git add "$dest"
    echo "$pack: policies unpacked into $dest"
  else
    echo "$pack: $(echo $pieces | wc -w) piece(s) kept, not all returned yet (call.sh names the rest)"
  fi
  rm -rf "$tmp"
done
git commit -qm "device call of $(date -u +%FT%TZ): raw results kept ($dest)"
echo "kept in $dest"
