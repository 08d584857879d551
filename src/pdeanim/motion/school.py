"""A school of fish: many copies of one rig, each at its own phase and tempo, evaluated exactly.

Fish ``f`` of a school shows, at school time ``t`` (seconds), its rig's cycle at::

    tau_f(t) = (phases[f] + speeds[f] * t) mod T

(``T`` the rig's loop length), translated by ``offsets[f]``. Every frame is the
rig's own frame at ``tau_f`` -- the same spine state, the same body map, every
fin re-solved from its four curves -- so ``School.frame(t)[f]`` equals
``rig.frames([tau_f])[0][0] + offsets[f]`` to rounding (about 1e-15 L); nothing is
tabulated or interpolated.

What makes it fast is the memory layout. The school is computed in a
**vertex-major** buffer ``(V, n, 3)`` (all fish's copies of vertex 0, then of
vertex 1, ...), where the fish and the coordinates form one contiguous axis of
``3 n`` numbers. Every step is then one large batched product over that axis:

* body: per grid row, one ``(ncol, 4) @ (4, 3n)`` product of the row's rest offsets
  (axial, lateral, normal, 1) with every fish's rotated-and-scaled frame of the row;
* fins: one real FFT over all fins' boundary curves of all fish, one product per
  frequency bin with the solver's (real) transfer table, and one inverse real FFT
  that writes the fin grids straight into the buffer.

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
            raise PdeanimError(f"school: speeds[{i}] is {speeds[i]}; a playback rate must be >= 0 (1 = the rig's tempo)")
        if offsets is None:
            offsets = np.zeros((n, 3))
        offsets = np.asarray(offsets, dtype=float)
        if offsets.shape != (n, 3):
            raise PdeanimError(f"school: offsets must have shape ({n}, 3), one 3-D position per fish, got {offsets.shape}")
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
        # fins: every fin grid must be stored whole and in order after the body for the one-shot synthesis
        self._fins = []
        start = sl.stop
        plain = True
        for p in range(1, len(rig.part_names)):
            lay = rig._layout(p)
            if lay is None:  # pragma: no cover
                raise PdeanimError(f"school: the grid layout of part {rig.part_names[p]!r} is not supported")
            self._fins.append(lay)
            fsl, ffirst, flast, fr0, fr1 = lay
            plain = plain and fsl.start == start and not ffirst and not flast
            start = fsl.stop
        self._fins_plain = plain
        if rig.fins:
            solver = rig.fin_solver
            K = rig.K
            if solver.order != 2 or len(solver.v) != K or not np.allclose(solver.v, 2 * np.pi * np.arange(K) / K):
                raise PdeanimError("school: the fin solver must be order 4 with its columns on the curves' samples")  # pragma: no cover
            # the order-4 curve rule X_u = 3 (P1 - P0), ... folded into the real transfer table (as swim._solve_batch)
            rule = np.array([[1, 0, 0, 0], [-3, 3, 0, 0], [0, 0, 0, 1], [0, 0, -3, 3]], dtype=float)
            self._Tr = np.ascontiguousarray(solver._T @ rule)  # (nb, nu, 4)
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

    def _write(self, state, g, out):
        n = self.n
        d = self.rig.deformer
        ea, eb, en = self._frame_vectors
        start, first, last, r0, r1, R = self._body
        ncol = self._ncol
        # the body: per row the frame (centre, k cos, k sin, k) of every fish, (R, 4, n, 3)
        C, kc, ks, k = d._at(self.rig.bind_body, state, g)  # (n, U, 3), (n, U) ...
        u = self._body_row_of
        kc, ks, k = kc[:, u].T[..., None], ks[:, u].T[..., None], k[:, u].T[..., None]  # (R, n, 1)
        co = np.empty((R, 4, n, 3))
        # out_j = C_j + la (ea_j kc + eb_j ks) + lb (eb_j kc - ea_j ks) + ln en_j k  (SpineDeformer.apply_rows)
        co[:, 0] = kc * ea + ks * eb
        co[:, 1] = kc * eb - ks * ea
        co[:, 2] = k * en
        co[:, 3] = C[:, u].transpose(1, 0, 2) + self.offsets[None]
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
            self._write_fins(state, g, flat)

    def _write_fins(self, state, g, flat):
        rig = self.rig
        d = rig.deformer
        n, K = self.n, rig.K
        nf = len(rig.fins)
        # boundary curves of every fin of every fish, curve samples outermost: (nf, 4, K, n, 3)
        P = np.empty((nf, 4, K, n, 3))
        for i, (bb, bc) in enumerate(zip(rig.bind_blend, rig.bind_curves)):
            P[i, 0] = d.apply(bb, state, g).transpose(1, 0, 2)
            P[i, 1:] = d.apply(bc, state, g).transpose(1, 2, 0, 3)
        # a translation of all four curves translates the fin (the rule's derivatives are differences)
        P += self.offsets
        S = np.fft.rfft(P.reshape(nf, 4, K, 3 * n), axis=2)  # (nf, 4, nb, 3n)
        Tr = self._Tr
        nb, nu = Tr.shape[:2]
        Y = np.empty((nf, nu, nb, 3 * n), dtype=complex)
        # real transfer functions: one real product per bin acts on Re and Im side by side
        np.matmul(Tr[None], S.transpose(0, 2, 1, 3).view(np.float64), out=Y.transpose(0, 2, 1, 3).view(np.float64))
        if self._fins_plain:
            sl0 = self._fins[0][0]
            block = flat[sl0.start:sl0.start + nf * nu * K].reshape(nf, nu, K, 3 * n)
            np.fft.irfft(Y, n=K, axis=2, out=block)
            return
        for i, (sl, first, last, r0, r1) in enumerate(self._fins):  # pragma: no cover - welded fin ends
            j = sl.start + (1 if first else 0)
            rows = r1 - r0
            np.fft.irfft(Y[i, r0:r1], n=K, axis=1, out=flat[j:j + rows * K].reshape(rows, K, 3 * n))
            if first or last:
                ends = np.fft.irfft(Y[i, [0, nu - 1]], n=K, axis=1)
                if first:
                    flat[sl.start] = ends[0, 0]
                if last:
                    flat[j + rows * K] = ends[1, 0]
