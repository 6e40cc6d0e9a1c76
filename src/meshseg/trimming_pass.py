"""One pass of stage 3 (boundary trimming): small regions (D8), then the
noisy-part walks along every chain (Eq. 4, D7a), with the records that let
a pass skip walks that would fail as they did in the previous pass.

See `meshseg.boundary_trimming` for the procedure. Every kernel is jitted
(``cache=True``).
"""

from __future__ import annotations

import numpy as np
from ._jit import njit

from meshseg.boundary_network import _cos
from meshseg.noisy_part_removal import _ball, _touch, _try_remove
from meshseg.region_noise import _may_trim


@njit(cache=True, helper=True)
def _cpos(t, length, cyc, bwd):
    """Chain position of walk position `t`."""
    if cyc:
        t = t % length
        return (length - t) % length if bwd else t
    return length - t if bwd else t


@njit(cache=True, helper=True)
def _pred_vertex(q, coff, cverts, seg):
    """Segment-vertex next to the junction end ``q = 2 * chain + end`` of a chain."""
    c = q // 2
    o = coff[c]
    length = coff[c + 1] - o - 1
    if q % 2 == 1:
        for k in range(length - 1, -1, -1):
            if seg[o + k]:
                return cverts[o + k]
    else:
        for k in range(1, length + 1):
            if seg[o + k]:
                return cverts[o + k]
    return -1


@njit(cache=True, helper=True)
def _is_small(r, faces, reg_off, reg_faces, order, on_boundary, vadj_off, vadj_nbr, vmark,
              vdist, queue, rmark, stamp):
    """Whether region `r` lies within `order` mesh edges of one of its boundary vertices.

    Leaves ``rmark == stamp[0]`` on the region's vertices when it returns.
    Returns (small, touched-a-dirty-vertex is left to the caller).
    """
    stamp[0] += 1
    rs = stamp[0]
    nrv = 0
    v0 = -1
    for i in range(reg_off[r], reg_off[r + 1]):
        f = reg_faces[i]
        for j in range(3):
            v = faces[f, j]
            if rmark[v] != rs:
                rmark[v] = rs
                nrv += 1
                v0 = v
    if v0 < 0:
        return False
    # Within `order` of one vertex puts every vertex within 2 * order of any.
    stamp[0] += 1
    nb = _ball(v0, 2 * order, vadj_off, vadj_nbr, vmark, vdist, stamp[0], queue)
    hit = 0
    for i in range(nb):
        if rmark[queue[i]] == rs:
            hit += 1
    if hit < nrv:
        return False
    # The centres are collected first: the balls below reuse `queue`.
    centres = np.empty(nrv, dtype=np.int64)
    nce = 0
    for i in range(nb):
        u = queue[i]
        if rmark[u] == rs and on_boundary[u]:
            centres[nce] = u
            nce += 1
    for t in range(nce):
        stamp[0] += 1
        nb = _ball(centres[t], order, vadj_off, vadj_nbr, vmark, vdist, stamp[0], queue)
        hit = 0
        for i in range(nb):
            if rmark[queue[i]] == rs:
                hit += 1
        if hit == nrv:
            return True
    return False


@njit(cache=True, helper=True)
def _absorb_small(noisy, rn, faces, labels, nb_off, nb_ids, on_border, on_boundary, reg_off, reg_faces,
                  order, dirty, vadj_off, vadj_nbr, vmark, vdist, queue, rmark, stamp, reach,
                  tmark, tdist, tqueue, touch, clock):
    """Small regions join a neighbour (D8, extended). Returns the number absorbed.

    A region is small when it lies within `order` mesh edges of one of its
    boundary vertices. A small region off the mesh border joins its only
    neighbour (D8), or else the neighbour sharing the longest boundary
    among those that are not small themselves (none: it stays).
    """
    k = on_border.shape[0]
    small = np.zeros(k, dtype=np.bool_)
    # A ball of radius `order` has at most `ball` vertices, and a region of
    # F faces has at least 3F / (max valence) vertices: bigger regions are
    # not small, without looking at them.
    dmax = 1
    for v in range(vadj_off.shape[0] - 1):
        dmax = max(dmax, vadj_off[v + 1] - vadj_off[v])
    ball = 1
    shell = 1
    for _ in range(order):
        shell *= dmax
        ball += shell
    # A noisy part is a few triangles: at most 2 N^2 (18 for N = 3), a third
    # of a regular N-ring. Without this bound a coarse fan (a cylinder's cap
    # of 64 triangles, all within 2 edges of each rim vertex) would count
    # as noise and vanish into the cylinder's side.
    max_faces = 2 * order * order
    for r in range(k):
        nf = reg_off[r + 1] - reg_off[r]
        if nf > max_faces or 3 * nf > ball * dmax:
            continue
        if nb_off[r + 1] > nb_off[r]:
            small[r] = _is_small(r, faces, reg_off, reg_faces, order, on_boundary, vadj_off,
                                 vadj_nbr, vmark, vdist, queue, rmark, stamp)
    # A region whose neighbourhood changed this pass (it touched an absorbed
    # region) waits for the next pass; the others see up-to-date neighbours.
    reg_dirty = np.zeros(k, dtype=np.bool_)
    gone = np.zeros(k, dtype=np.bool_)
    changed = 0
    for r in range(k):
        if not small[r] or on_border[r] or reg_dirty[r]:
            continue
        s = -1
        if nb_off[r + 1] - nb_off[r] == 1:
            if _may_trim(noisy, rn, r, nb_ids[nb_off[r]]):
                s = nb_ids[nb_off[r]]
        else:
            for i in range(nb_off[r], nb_off[r + 1]):
                if not small[nb_ids[i]] and noisy[nb_ids[i]] == 1:
                    s = nb_ids[i]
                    break
        if s < 0 or gone[s]:
            continue
        blocked = False
        for i in range(reg_off[r], reg_off[r + 1]):
            for j in range(3):
                blocked = blocked or dirty[faces[reg_faces[i], j]]
        if blocked:
            continue
        for i in range(reg_off[r], reg_off[r + 1]):
            f = reg_faces[i]
            labels[f] = s
            for j in range(3):
                dirty[faces[f, j]] = True
        _touch(reg_faces[reg_off[r]:], reg_off[r + 1] - reg_off[r], faces, reach, vadj_off,
               vadj_nbr, tmark, tdist, tqueue, stamp, touch, clock)
        gone[r] = True
        reg_dirty[r] = True
        for i in range(nb_off[r], nb_off[r + 1]):
            reg_dirty[nb_ids[i]] = True
        changed += 1
    return changed


@njit(cache=True)
def _chain_preds(coff, cverts, seg, partner):
    """``pred[c, end]``: the predecessors ``(p0, p1)`` of a walk starting at that chain end.

    They are the segment-vertices next to the junction on the chains that
    continue either region's loop there (-1: none); see `_trim_pass`.
    """
    nc = coff.shape[0] - 1
    pred = -np.ones((nc, 2, 2), dtype=np.int64)
    for c in range(nc):
        for end in range(2):
            p0 = -1
            p1 = -1
            for side in range(2):
                q = partner[c, end, side]
                if q >= 0:
                    pv = _pred_vertex(q, coff, cverts, seg)
                    if p0 < 0:
                        p0 = pv
                    elif pv != p0:
                        p1 = pv
            pred[c, end, 0] = p0
            pred[c, end, 1] = p1
    return pred


@njit(cache=True, helper=True)
def _same_window(cverts, seg, o, length, cyc, bwd, iv, pcverts, pseg, po, plen, pcyc, pbwd, piv,
                 width, at_end):
    """Whether a walk from walk position `iv` reads the chain data a previous walk read.

    The previous walk (from `piv` on the previous pass's chain) saw `width`
    positions after its start and stopped at the last one: at a vertex
    outside the ball (or its start again), or past the chain's end when
    `at_end`. The new walk reads the same when it sees the same vertices and
    segment-vertex flags and stops at the same offset.
    """
    for i in range(1, width + 1):
        t = iv + i
        exists = not (t - iv > length or (not cyc and t > length))
        if i == width and at_end:
            return not exists
        if not exists:
            return False
        cp = _cpos(t, length, cyc, bwd)
        pcp = _cpos(piv + i, plen, pcyc, pbwd)
        if cverts[o + cp] != pcverts[po + pcp]:
            return False
        if i < width and seg[o + cp] != pseg[po + pcp]:
            return False
    return True


@njit(cache=True)
def _trim_pass(noisy, rn, vertices, faces, labels, face_edges, e_off, e_faces, vadj_off, vadj_nbr,
               vadj_edge, slot_len, slot_faces, coff, cverts, cedges, cpair, seg, cyclic, pred,
               nb_off, nb_ids,
               on_border, on_boundary, reg_off, reg_faces, order, cos_limit, dirty, vmark, vdist,
               vloc, queue, rmark, fmark, fvis, emark, stamp, tmark, tdist, tqueue, touch, clock,
               sdd, sint, hk, hi, rec, keys, walk_at, pcoff, pcverts, pseg, pcpair, pcyclic,
               pchain, prec):
    """One trimming pass: small regions, then noisy parts. Returns the number of changes.

    Walks that cannot succeed are skipped. ``rec[p, bwd]`` records the walk
    from chain position `p` in that direction: ``(time, width, at_end, P0,
    P1)``, `time` being the `clock` at which it failed without meeting a
    vertex changed in its pass (-1: it did not) and `width` how many chain
    positions it read after its start. Such a walk reads only its
    predecessors, those chain positions and the labels within ``order + 2``
    edges of its start. The walk from the same vertex along the same
    boundary edge (``walk_at[key]``, `key` from `keys`, into the previous
    pass's `prec`) that reads the same chain data, with no face within that
    distance changed since (`touch`, kept by `_touch` with one edge of
    margin), fails the same way: it is skipped and inherits the record.
    """
    reach = order + 3
    changed = _absorb_small(noisy, rn, faces, labels, nb_off, nb_ids, on_border, on_boundary, reg_off,
                            reg_faces, order, dirty, vadj_off, vadj_nbr, vmark, vdist, queue,
                            rmark, stamp, reach, tmark, tdist, tqueue, touch, clock)
    nc = cpair.shape[0]
    for c in range(nc):
        ra = cpair[c, 0]
        rb = cpair[c, 1]
        if ra < 0:
            continue
        if not _may_trim(noisy, rn, ra, rb):
            continue  # a crease between clean patches is a feature, not noise
        o = coff[c]
        length = coff[c + 1] - o - 1
        cyc = cyclic[c]
        npos = length if cyc else length + 1
        sv = np.empty(npos, dtype=np.int64)
        for bwd in (False, True):
            b = 1 if bwd else 0
            k = 0
            for t in range(npos):
                if seg[o + _cpos(t, length, cyc, bwd)]:
                    sv[k] = t
                    k += 1
            if cyc and k < 3:
                continue
            n_start = k if cyc else k - 1
            for j in range(n_start):
                iv = sv[j]
                pos = o + _cpos(iv, length, cyc, bwd)
                vv = cverts[pos]
                p0 = -1
                p1 = -1
                if cyc or j > 0:
                    p0 = cverts[o + _cpos(sv[(j - 1) % k], length, cyc, bwd)]
                else:
                    p0 = pred[c, b, 0]
                    p1 = pred[c, b, 1]
                if p0 < 0:
                    continue
                # The walk's first boundary edge, directed away from `vv`.
                nxt = cverts[o + _cpos(iv + 1, length, cyc, bwd)]
                e1 = cedges[o + _cpos(iv + 1, length, cyc, bwd)] if bwd else cedges[pos]
                key = 2 * e1 + (0 if vv < nxt else 1)
                keys[pos, b] = key
                r = walk_at[key]
                if r >= 0:
                    pp = r // 2
                    pb = r % 2
                    last = prec[pp, pb, 0]
                    pc = pchain[pp]
                    if (last >= 0 and touch[vv] <= last and prec[pp, pb, 2] < 2
                            and prec[pp, pb, 3] == p0 and prec[pp, pb, 4] == p1
                            and pcpair[pc, 0] == ra and pcpair[pc, 1] == rb):
                        po = pcoff[pc]
                        plen = pcoff[pc + 1] - po - 1
                        pcyc = pcyclic[pc]
                        piv = _cpos(pp - po, plen, pcyc, pb == 1)
                        if _same_window(cverts, seg, o, length, cyc, bwd, iv, pcverts, pseg, po,
                                        plen, pcyc, pb == 1, piv, prec[pp, pb, 1],
                                        prec[pp, pb, 2] == 1):
                            for i in range(5):
                                rec[pos, b, i] = prec[pp, pb, i]
                            continue
                if dirty[vv]:
                    continue
                start_clock = clock[0]
                stamp[0] += 1
                bs = stamp[0]
                _ball(vv, order, vadj_off, vadj_nbr, vmark, vdist, bs, queue)
                big = False
                nball = 0
                nseg = 0
                t = iv
                done = False
                clean = True
                at_end = 0
                while not done:
                    t += 1
                    if t - iv > length:
                        at_end = 2
                        break
                    if not cyc and t > length:
                        at_end = 1
                        break
                    cp = _cpos(t, length, cyc, bwd)
                    w = cverts[o + cp]
                    if w == vv or vmark[w] != bs or vdist[w] > order:
                        break
                    if not seg[o + cp]:
                        continue
                    nseg += 1
                    if nseg < 2:
                        continue
                    hit = _cos(vertices, vv, p0, w) <= cos_limit
                    if not hit and p1 >= 0:
                        hit = _cos(vertices, vv, p1, w) <= cos_limit
                    if not hit:
                        continue
                    if not big:
                        # The larger ball holds the smaller one with the same
                        # distances, so the walk goes on with the new stamp.
                        stamp[0] += 1
                        bs = stamp[0]
                        nball = _ball(vv, order + 2, vadj_off, vadj_nbr, vmark, vdist, bs, queue)
                        for i in range(nball):
                            vloc[queue[i]] = i
                        big = True
                    nd = t - iv
                    dv = np.empty(nd + 1, dtype=np.int64)
                    de = np.empty(nd, dtype=np.int64)
                    for i in range(nd + 1):
                        dv[i] = cverts[o + _cpos(iv + i, length, cyc, bwd)]
                    for i in range(nd):
                        if bwd:
                            de[i] = cedges[o + _cpos(iv + i + 1, length, cyc, bwd)]
                        else:
                            de[i] = cedges[o + _cpos(iv + i, length, cyc, bwd)]
                    res = _try_remove(dv, de, ra, rb, order, nball, vertices, faces, labels,
                                      face_edges, e_off, e_faces, vadj_off, vadj_nbr, vadj_edge,
                                      slot_len, slot_faces,
                                      dirty, vmark, vdist, vloc, queue, fmark, fvis, emark,
                                      stamp, bs, reach, tmark, tdist, tqueue, touch, clock,
                                      sdd, sint, hk, hi)
                    if res == 1:
                        changed += 1
                        done = True
                    elif res < 0:
                        clean = False
                if clean and not done:
                    rec[pos, b, 0] = start_clock
                    rec[pos, b, 1] = t - iv
                    rec[pos, b, 2] = at_end
                    rec[pos, b, 3] = p0
                    rec[pos, b, 4] = p1
    return changed
