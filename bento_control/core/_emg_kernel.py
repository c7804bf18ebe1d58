"""The compiled sample loop of :class:`bento_control.core.emg.EmgProcessor` (no
co-contraction): envelope, normalisation and switch detection with the same arithmetic, in
the same order, as the Python classes, so the numbers are the same to the bit."""
from numba import njit


@njit(cache=True)
def process(x, buf, total, state, rest, mvc, dt, threshold, release, refractory, level):
    """Samples ``x`` (n, 3), already rectified; ``buf``/``total`` the envelope's ring buffer
    and sums, ``state`` = [t, ring index, count, armed, last switch t] (updated in place);
    ``level`` gets the normalised levels after the last sample. Returns whether a switch fired."""
    n = buf.shape[0]
    t, i, count = state[0], int(state[1]), int(state[2])
    armed, last = state[3] != 0.0, state[4]
    pressed = False
    for k in range(x.shape[0]):
        t += dt
        for c in range(3):
            total[c] += x[k, c] - buf[i, c]
            buf[i, c] = x[k, c]
        i = (i + 1) % n
        count = min(count + 1, n)
        for c in range(3):
            v = (total[c] / max(count, 1) - rest[c]) / (mvc[c] - rest[c])
            level[c] = min(max(v, 0.0), 1.0)
        fired = False
        if armed and level[2] >= threshold:
            armed = False
            if not t - last < refractory:
                last = t
                fired = True
        elif not armed and level[2] <= release:
            armed = True
        pressed = fired or pressed
    state[0], state[1], state[2] = t, i, count
    state[3], state[4] = 1.0 if armed else 0.0, last
    return pressed
