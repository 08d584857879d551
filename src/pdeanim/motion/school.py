"""A school of fish: many copies of one rig, each at its own phase and tempo, evaluated exactly.

Fish ``f`` of a school shows, at school time ``t`` (seconds), its rig's cycle at::

    tau_f(t) = (phases[f] + speeds[f] * t) mod T

(``T`` the rig's loop length), translated by ``offsets[f]``. Every frame is the
rig's own frame at ``tau_f`` -- the same spine state, the same body map, every
fin re-solved from its four curves -- so ``School.frame(t)[f]`` equals
``rig.frames([tau_f])[0][0] + offsets[f]`` to rounding (measured at most 2e-14 L
with offsets up to 3 L, 1e-15 relative); nothing is tabulated or interpolated in time.

What makes it fast is the memory layout. The school is computed in a
**vertex-major** buffer ``(V, n, 3)`` (all fish's copies of vertex 0, then of
vertex 1, ...), where the fish and the coordinates form one contiguous axis of
``3 n`` numbers. Every step is then one large batched product over that axis:

* body: per grid row, one ``(ncol, 4) @ (4, 3n)`` product of the row's rest offsets
  (axial, lateral, normal, 1) with every fish's rotated-and-scaled frame of the row;
* fins, one fin at a time for all fish: the real DFT of its four boundary curves as
  one ``(K, K) @ (K, 3n)`` product, one product per frequency row with the fin
  solver's (real) transfer table (the order-4 curve rule folded in, as
  ``swim._solve_batch``), and the inverse real DFT as one ``(K, K) @ (K, 3n)``
  product per grid row that writes the fin grid straight into the buffer.

Cost (2-core machine, 100 trout with 5 fins at 41 x 41, 1.6 M vertices): about 22 ms
per school frame with a reused ``out`` buffer, against about 90 ms for
``FishRig.frames`` at the 100 fish times (``benchmarks/bench_swim.py``). The time goes
to the spine state (about 6 ms, :meth:`pdeanim.motion.spine.SpineDeformer.state`), the fins (about 8 ms) and
the body (about 3 ms), the rest to gathers and transposes of the midline.

:meth:`School.frame` returns the ``(n, V, 3)`` transposed view of that buffer
(``X[f]`` is fish ``f``, a strided ``(V, 3)`` view). ``np.ascontiguousarray``
turns it into fish-major memory, at a cost larger than the frame itself
(about 35 ms for 100 trout at 41 x 41 on a 2-core machine).
"""

from __future__ import annotations

import numpy as np

from ..errors import PdeanimError


def _vector(values, n, name, what="number"):
    a = np.asarray(values, dtype=float)
    if a.ndim == 0:
        a = np.full(n if n is not None else 1, float(a))
    if a.ndim != 1 or (n is not None and a.shape[0] != n):
        want = f"({n},)" if n is not None else "(n,)"
        raise PdeanimError(f"school: {name} must be a {want} array of {what}s, one per fish, got shape {a.shape}")
    bad = ~np.isfinite(a)
    if bad.any():
        i = int(np.argmax(bad))
        raise PdeanimError(f"school: {name}[{i}] is {a[i]}; every {name[:-1]} must be a finite {what}")
    return a


class School:
    """``n`` fish of one :class:`~pdeanim.motion.swim.FishRig`, each at its own phase and speed.

    Parameters
    ----------
    rig : FishRig
        The fish every member of the school is (its species, options, fins, grid).
    phases : (n,) array
        Seconds into the cycle at school time 0, one per fish (any real; taken mod T).
    speeds : (n,) array or float
        Playback rate of each fish's cycle (1 = the rig's own tempo; 1.5 beats 50 %
        faster). Finite and >= 0.
    offsets : (n, 3) array, optional
        Where each fish swims (model units), added to its vertices; default the origin.

    Attributes
    ----------
    n : int
        Number of fish.
    n_vertices : int
        Vertices per fish, V (``len(rig.part)``).
    faces : (nF, 3) int array
        The rig's faces (every fish shares them).

    Examples
    --------
    >>> import numpy as np
    >>> from pdeanim.motion.swim import FishRig, SwimOptions
    >>> rig = FishRig("trout", SwimOptions(grid=(21, 21)))
    >>> school = School(rig, phases=[0.0, 0.25], speeds=[1.0, 1.5])
    >>> X = school.frame(0.1)
    >>> X.shape == (2, len(rig.part), 3)
    True
    >>> tau = school.times(0.1)
    >>> bool(np.allclose(X[1], rig.frames([tau[1]])[0][0], rtol=0, atol=1e-12))
    True
    """

    def __init__(self, rig, phases, speeds=1.0, offsets=None):
        phases = _vector(phases, None, "phases")
        n = phases.shape[0]
        if n < 1:
            raise PdeanimError("school: phases is empty; give at least one fish (one phase per fish)")
        speeds = _vector(speeds, n, "speeds")
        if np.any(speeds < 0):
            i = int(np.argmax(speeds < 0))
            raise PdeanimError(f"school: speeds[{i}] is {speeds[i]}; a playback rate must be >= 0 "
                               f"(1 = the rig's tempo)")
        if offsets is None:
            offsets = np.zeros((n, 3))
        offsets = np.asarray(offsets, dtype=float)
        if offsets.shape != (n, 3):
            raise PdeanimError(f"school: offsets must have shape ({n}, 3), one 3-D position per fish, "
                               f"got {offsets.shape}")
        if not np.all(np.isfinite(offsets)):
            i = int(np.argwhere(~np.isfinite(offsets))[0, 0])
            raise PdeanimError(f"school: offsets[{i}] is not finite; every offset must be three finite numbers")
        self.rig = rig
        self.n = n
        self.phases, self.speeds, self.offsets = phases, speeds, offsets
        self.period = float(rig.plan.period)
        self.n_vertices = len(rig.part)
        self.faces = rig.faces
        self._prepare()

    # ------------------------------------------------------------------ set-up

    def _prepare(self):
        rig = self.rig
        d = rig.deformer
        # body: rows of the grid binding, each with one ξ; offsets in the (axial, lateral, normal) frame
        lay = rig._layout(0)
        if lay is None:  # pragma: no cover - a grid layout the fast path does not know
            raise PdeanimError("school: this rig's body grid layout is not the welded-rows layout School supports")
        sl, first, last, r0, r1 = lay
        b = rig.bind_body
        R, ncol = b.shape
        self._ncol = ncol
        self._body_row_of = b.inverse.reshape(R, ncol)[:, 0]
        loc = b.local.reshape(R, ncol, 3)
        L = np.empty((R, ncol, 4))
        L[..., :3] = loc
        L[..., 3] = 1.0
        self._L = L
        self._body = (sl.start, first, last, r0, r1, R)
        # fins: where each fin's grid rows go
        self._fins = []
        for p in range(1, len(rig.part_names)):
            lay = rig._layout(p)
            if lay is None:  # pragma: no cover
                raise PdeanimError(f"school: the grid layout of part {rig.part_names[p]!r} is not supported")
            self._fins.append(lay)
        # where each body row sits on the midline: node interval and weight (rows are bound at nodes)
        self._body_iw = (b.uniq_idx[self._body_row_of], b.uniq_w[self._body_row_of])
        if rig.fins:
            solver = rig.fin_solver
            K = rig.K
            if solver.order != 2 or len(solver.v) != K or not np.allclose(solver.v, 2 * np.pi * np.arange(K) / K):
                # pragma: no cover - FishRig always builds it so
                raise PdeanimError("school: the fin solver must be order 4 with its columns on the curves' samples")
            # every fin's four boundary curves as one table of points, (fin, curve, sample) order
            idx, w, loc = [], [], []
            for bb, bc in zip(rig.bind_blend, rig.bind_curves):
                for bnd in (bb, bc):
                    idx.append(bnd.uniq_idx[bnd.inverse])
                    w.append(bnd.uniq_w[bnd.inverse])
                    loc.append(bnd.local)
            self._fin_iw = (np.concatenate(idx), np.concatenate(w))
            self._fin_local = np.concatenate(loc)  # (nf 4 K, 3) offsets (axial, lateral, normal)
            # the order-4 curve rule X_u = 3 (P1 - P0), ... folded into the real transfer table (as swim._solve_batch)
            rule = np.array([[1, 0, 0, 0], [-3, 3, 0, 0], [0, 0, 0, 1], [0, 0, -3, 3]], dtype=float)
            Tr = solver._T @ rule  # (nb, nu, 4), real
            # the real DFT as K rows: Re of bins 0..K/2, Im of bins 1..(K-1)/2 (Im of bin 0 and of the
            # Nyquist bin vanish for real curves), and the inverse real DFT (solver.synthesis) on them
            nb = Tr.shape[0]
            cos_bins = np.arange(nb)
            sin_bins = np.arange(1, (K - 1) // 2 + 1)
            v = np.arange(K)
            th_c = 2 * np.pi * np.outer(cos_bins, v) / K
            th_s = 2 * np.pi * np.outer(sin_bins, v) / K
            self._dft = np.vstack([np.cos(th_c), -np.sin(th_s)])  # (K, K): rows -> [Re; Im] of rfft
            weight = np.full(nb, 2.0 / K)
            weight[0] = 1.0 / K
            if K % 2 == 0:
                weight[-1] = 1.0 / K
            self._idft = np.ascontiguousarray(np.vstack([weight[:, None] * np.cos(th_c),
                                                         -weight[sin_bins, None] * np.sin(th_s)]).T)  # (K, K)
            self._Tr = np.ascontiguousarray(np.concatenate([Tr, Tr[sin_bins]]))  # (K rows, nu, 4)
        ea, eb, en = d.ea, d.eb, d.en
        self._frame_vectors = (ea, eb, en)

    # ------------------------------------------------------------------ public

    def times(self, t) -> np.ndarray:
        """(n,) the time in its own cycle (seconds, on [0, T)) that each fish shows at school time ``t``."""
        t = float(t)
        if not np.isfinite(t):
            raise PdeanimError(f"school: time t must be a finite number of seconds, got {t}")
        return np.mod(self.phases + self.speeds * t, self.period)

    def empty(self) -> np.ndarray:
        """A vertex-major buffer (V, n, 3) float64 for :meth:`frame`'s ``out``."""
        return np.empty((self.n_vertices, self.n, 3))

    def frame(self, t, out=None) -> np.ndarray:
        """Every fish's vertices at school time ``t``: (n, V, 3) float64, model units.

        Parameters
        ----------
        t : float
            School time (seconds).
        out : (V, n, 3) float64 C-contiguous array, optional
            The vertex-major buffer to write (from :meth:`empty`); reusing one saves
            the allocation. The result is ``out.transpose(1, 0, 2)``.

        Returns
        -------
        (n, V, 3) array
            A transposed view of the vertex-major buffer: ``X[f]`` is fish ``f``.
        """
        if out is None:
            out = self.empty()
        elif (not isinstance(out, np.ndarray) or out.shape != (self.n_vertices, self.n, 3)
              or out.dtype != np.float64 or not out.flags.c_contiguous):
            got = f"{out.dtype} {out.shape}" if isinstance(out, np.ndarray) else type(out).__name__
            raise PdeanimError(f"school: out must be a C-contiguous float64 array of shape "
                               f"({self.n_vertices}, {self.n}, 3) (School.empty()), got {got}")
        tau = self.times(t)
        rig = self.rig
        state = rig.deformer.state(tau)
        g = None
        self._write(state, g, out)
        if rig.flags["preserve_volume"] and rig.volume_iterations > 0:
            # the rig's global volume correction, fish by fish (FishRig._frames_full)
            from ..metrics.swim import mesh_volume

            if rig.rest_volume is None:
                rig.rest_volume = float(mesh_volume(rig.rest_vertices(), rig.body_faces))
            g = np.ones(self.n)
            for _ in range(rig.volume_iterations):
                X = out.transpose(1, 0, 2) - self.offsets[:, None, :]
                g = g * np.sqrt(rig.rest_volume / mesh_volume(X, rig.body_faces))
                self._write(state, g, out)
        return out.transpose(1, 0, 2)

    # ------------------------------------------------------------------ kernels

    def _midline_at(self, st, iw, g):
        """Centre (P, n, 3), k cos, k sin, k (P, n) at points (node interval, weight) -- SpineDeformer._at."""
        centre, angle, scale = st
        i, w = iw
        if not np.any(w):  # on the nodes (the body rows): a plain gather, the same numbers
            C, ang, k = centre[i], angle[i], scale[i]
        else:
            w1 = w[:, None]
            C = (1 - w1)[..., None] * centre[i] + w1[..., None] * centre[i + 1]
            ang = (1 - w1) * angle[i] + w1 * angle[i + 1]
            k = (1 - w1) * scale[i] + w1 * scale[i + 1]
        if g is not None:
            k = k * g[None]
        return C, np.cos(ang) * k, np.sin(ang) * k, k

    def _write(self, state, g, out):
        n = self.n
        ea, eb, en = self._frame_vectors
        start, first, last, r0, r1, R = self._body
        ncol = self._ncol
        # the midline per node, fish innermost: (S, n, 3), (S, n), (S, n)
        st = (np.ascontiguousarray(state.centre.transpose(1, 0, 2)), np.ascontiguousarray(state.angle.T),
              np.ascontiguousarray(state.scale.T))
        # the body: per row the frame (k cos, k sin, k, centre) of every fish, (R, 4, n, 3)
        C, kc, ks, k = self._midline_at(st, self._body_iw, g)
        kc, ks, k = kc[..., None], ks[..., None], k[..., None]
        co = np.empty((R, 4, n, 3))
        # out_j = C_j + la (ea_j kc + eb_j ks) + lb (eb_j kc - ea_j ks) + ln en_j k  (SpineDeformer.apply_rows)
        co[:, 0] = kc * ea + ks * eb
        co[:, 1] = kc * eb - ks * ea
        co[:, 2] = k * en
        np.add(C, self.offsets, out=co[:, 3])
        co = co.reshape(R, 4, 3 * n)
        flat = out.reshape(self.n_vertices, 3 * n)
        i = start + (1 if first else 0)
        rows = r1 - r0
        np.matmul(self._L[r0:r1], co[r0:r1], out=flat[i:i + rows * ncol].reshape(rows, ncol, 3 * n))
        if first:  # the collapsed snout: column 0 of row 0
            flat[start] = self._L[0, 0] @ co[0]
        if last:
            flat[i + rows * ncol] = self._L[R - 1, 0] @ co[R - 1]
        if self.rig.fins:
            self._write_fins(st, g, flat)

    def _write_fins(self, st, g, flat):
        rig = self.rig
        n, K = self.n, rig.K
        nf = len(rig.fins)
        ea, eb, en = self._frame_vectors
        # boundary curves of every fin of every fish, (nf 4 K, n, 3): the map of SpineDeformer.apply
        C, kc, ks, k = self._midline_at(st, self._fin_iw, g)
        la, lb, ln = (self._fin_local[:, j, None] for j in range(3))
        comps = (kc * la - ks * lb, ks * la + kc * lb, k * ln)  # axial, lateral, normal
        # a translation of all four curves translates the fin (the rule's derivatives are differences)
        P = C + self.offsets
        for j in range(3):
            for e, comp in zip((ea, eb, en), comps):
                if e[j] == 1:
                    P[..., j] += comp
                elif e[j] == -1:
                    P[..., j] -= comp
                elif e[j] != 0:  # pragma: no cover - general planes
                    P[..., j] += e[j] * comp
        P = P.reshape(nf, 4, K, 3 * n)
        Tr = self._Tr
        nu = Tr.shape[1]
        # fin by fin (one fin's spectra stay in cache): the real DFT of its four curves, one real product
        # per frequency row with the transfer table, and the inverse real DFT straight into the buffer;
        # every product has 3n columns
        Y = np.empty((nu, K, 3 * n))
        for i, (sl, first, last, r0, r1) in enumerate(self._fins):
            S = np.matmul(self._dft, P[i])  # (4, K rows, 3n)
            np.matmul(Tr, S.transpose(1, 0, 2), out=Y.transpose(1, 0, 2))
            j = sl.start + (1 if first else 0)
            rows = r1 - r0
            np.matmul(self._idft, Y[r0:r1], out=flat[j:j + rows * K].reshape(rows, K, 3 * n))
            if first:  # pragma: no cover - welded fin ends (not on the built-in fish)
                flat[sl.start] = self._idft[0] @ Y[0]
            if last:  # pragma: no cover
                flat[j + rows * K] = self._idft[0] @ Y[nu - 1]
