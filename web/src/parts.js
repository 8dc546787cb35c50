// The page's copies of the rules in parts/src/parts.cpp (names, mirrored names, the palette, the
// geodesic ball); the server recomputes the ball on save, so the saved file never depends on
// these.

// matplotlib's tab10, as partColor() in parts.cpp.
export const PALETTE = ['#1f77b4', '#ff7f0e', '#2ca02c', '#d62728', '#9467bd', '#8c564b', '#e377c2', '#7f7f7f', '#bcbd22', '#17becf'];

export function validPartName(name) {
  return /^[A-Za-z0-9_.-]{1,64}$/.test(name);
}

// "left_hand" -> "right_hand", "foot_L" -> "foot_R", otherwise NAME_mirror (mirroredName()).
export function mirroredName(name) {
  const swaps = [['left', 'right'], ['Left', 'Right'], ['LEFT', 'RIGHT'], ['_l', '_r'], ['_L', '_R'], ['.l', '.r'], ['.L', '.R']];
  for (const [a, b] of swaps) {
    for (const [from, to] of [[a, b], [b, a]]) {
      if (from.length === 2) {
        if (name.length > from.length && name.endsWith(from)) return name.slice(0, name.length - from.length) + to;
      } else {
        const at = name.indexOf(from);
        if (at >= 0) return name.slice(0, at) + to + name.slice(at + from.length);
      }
    }
  }
  return `${name}_mirror`;
}

// Vertices whose smallest geodesic distance to a seed is <= radius, ascending; seeds included.
// rows[i] holds the distances (float32, as the bundle's float16 read by the server) from seeds[i].
export function ballOf(rows, seeds, radius, n) {
  const out = [];
  const isSeed = new Set(seeds);
  for (let v = 0; v < n; ++v) {
    let d = Infinity;
    for (const r of rows) if (r[v] < d) d = r[v];
    if (d <= radius || isSeed.has(v)) out.push(v);
  }
  return out;
}
