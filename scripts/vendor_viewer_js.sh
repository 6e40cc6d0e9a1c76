#!/usr/bin/env bash
# Rebuild the vendored three.js bundle of the HTML viewer.
#
# Installs three and esbuild from the npm registry into a temporary
# directory, bundles the parts of three.js the viewer uses plus its
# OrbitControls into one minified classic script that defines the global
# `MESHSEG_THREE`, and copies it with three's licence into the package:
#
#   src/meshseg/data/viewer/three.min.js
#   src/meshseg/data/viewer/three-LICENSE
#
# Run by hand after changing THREE_VERSION or the list of imports below.
set -euo pipefail
THREE_VERSION="${THREE_VERSION:-0.187.0}"
ESBUILD_VERSION="${ESBUILD_VERSION:-0.28.2}"
repo="$(cd "$(dirname "$0")/.." && pwd)"
out="$repo/src/meshseg/data/viewer"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cd "$work"
npm init -y >/dev/null
npm install --silent --no-audit --no-fund "three@$THREE_VERSION" "esbuild@$ESBUILD_VERSION"
cat > entry.js <<'JS'
export {
  AmbientLight, BufferAttribute, BufferGeometry, Color, ColorManagement, DirectionalLight,
  DoubleSide, Float32BufferAttribute, LineBasicMaterial, LineSegments,
  LinearSRGBColorSpace, Mesh, MeshBasicMaterial, MeshLambertMaterial,
  NoToneMapping, PerspectiveCamera, Points, PointsMaterial, Scene, Sphere,
  Uint8BufferAttribute, Vector3, WebGLRenderTarget, WebGLRenderer,
  REVISION,
} from "three";
export { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";
JS
npx esbuild entry.js --bundle --minify --format=iife --global-name=MESHSEG_THREE \
  --legal-comments=none --target=es2020 --outfile=three.min.js
mkdir -p "$out"
{
  printf '/* three.js r%s (MIT, see three-LICENSE) with OrbitControls, bundled by scripts/vendor_viewer_js.sh */\n' "${THREE_VERSION#0.}"
  cat three.min.js
} > "$out/three.min.js"
cp node_modules/three/LICENSE "$out/three-LICENSE"
ls -l "$out"
