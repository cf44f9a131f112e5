/*
 * Stage IV's inner loops, compiled: ray marching in the radar label image, rasterising radar
 * contours and error-polygon strips onto the polar grid, extent pairs and intersection areas.
 * At the end, the tracker's scan step, which is held to a different standard (see there).
 *
 * Each function does, element by element and in the same order, the arithmetic of the NumPy
 * code it stands in for (anytimefusion/fusion/polar.py and rays.py), so that the results are
 * the same bit for bit: no fused multiply-add (built with -ffp-contract=off), the same
 * association, NumPy's minimum/maximum (a NaN operand wins), and no transcendental function
 * (the callers take the arctangent from NumPy). tests/unit/fusion/test_kernels.py holds both
 * paths to that.
 *
 * Arrays come in through the buffer protocol: C-contiguous, of the dtype each argument names
 * (float64, int64, or uint8/bool; anything else raises TypeError), outputs writable (the
 * callers in polar.py, rays.py and core.py make them so). Every index read from an array is
 * checked against the array it indexes, and every size, offset and count product is checked
 * without overflowing (int64 arithmetic that NumPy's wraps round wraps here too, through
 * unsigned integers, never by signed overflow, which C leaves undefined); a bad one raises
 * ValueError instead of reading or writing out of bounds
 * (tests/unit/fusion/test_kernels_bad_args.py).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

/* np.pi, the double NumPy's np.degrees divides 180 by */
#define AF_PI 3.141592653589793

/* NumPy's np.minimum / np.maximum on two doubles: a NaN in either gives NaN (the first of two
   NaNs), and of two equal operands the second (so min(-0.0, 0.0) is 0.0 and min(0.0, -0.0) is
   -0.0, in its scalar and SIMD loops, ufunc.at and reductions alike: checked on NumPy 2.2) */
static inline double np_min(double a, double b) { return (a < b || isnan(a)) ? a : b; }
static inline double np_max(double a, double b) { return (a > b || isnan(a)) ? a : b; }

/* int64 arithmetic that wraps round as NumPy's does (C leaves signed overflow undefined) */
static inline int64_t wadd(int64_t a, int64_t b) { return (int64_t)((uint64_t)a + (uint64_t)b); }
static inline int64_t wsub(int64_t a, int64_t b) { return (int64_t)((uint64_t)a - (uint64_t)b); }

/* NumPy's np.mod (np.remainder) of doubles: fmod, moved to the sign of b, +-0 as b's sign */
static inline double np_remainder(double a, double b) {
    double mod = fmod(a, b);
    if (b == 0.0) return mod;
    if (mod != 0.0) {
        if ((b < 0) != (mod < 0)) mod += b;
    } else {
        mod = copysign(0.0, b);
    }
    return mod;
}

/* NumPy's cast of a double to int64 (astype), without C's undefined behaviour for NaN and
   values beyond the int64 range: there x86's conversion instruction, which NumPy's cast
   compiles to, gives int64.min; arm64's saturates (NaN to 0). */
static inline int64_t cast_i64(double x) {
    if (x >= -9223372036854775808.0 && x < 9223372036854775808.0) return (int64_t)x;
#if defined(__aarch64__)
    return isnan(x) ? 0 : (x > 0 ? INT64_MAX : INT64_MIN);
#else
    return INT64_MIN;
#endif
}

/* geometry.wrap_180: into (-180, 180] (checked bitwise against it on 4e6 values, with signed
   zeros, the bounds, infinities and NaN) */
static inline double wrap_180(double x) {
    double w = np_remainder(x + 180.0, 360.0) - 180.0;
    return w == -180.0 ? 180.0 : w;
}

typedef struct {
    Py_buffer view;
    Py_ssize_t n; /* items */
} Arr;

/* Whether a buffer format is that of kind 'f' (float64), 'i' (int64) or 'b' (uint8 or bool),
   in native byte order. */
static int format_is(const char *fmt, Py_ssize_t itemsize, char kind) {
    if (fmt == NULL) fmt = "B";
    if (*fmt == '@' || *fmt == '=' || *fmt == '<') fmt++; /* (x86 and arm64: little-endian) */
    if (fmt[0] == '\0' || fmt[1] != '\0') return 0;
    switch (kind) {
        case 'f': return itemsize == 8 && fmt[0] == 'd';
        case 'i': return itemsize == 8 && (fmt[0] == 'l' || fmt[0] == 'q');
        default: return itemsize == 1 && (fmt[0] == 'B' || fmt[0] == '?');
    }
}

/* Fills `a` from object `o`: C-contiguous, of `kind` (see format_is), writable if asked. */
static int arr_get(PyObject *o, Arr *a, char kind, int writable, const char *name) {
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(o, &a->view, flags) < 0) {
        PyErr_Format(PyExc_TypeError, "%s: a C-contiguous%s array is needed", name,
                     writable ? " writable" : "");
        return -1;
    }
    if (!format_is(a->view.format, a->view.itemsize, kind) || a->view.len % a->view.itemsize) {
        const char *want = kind == 'f' ? "8 bytes (float64)"
                           : kind == 'i' ? "8 bytes (int64)"
                                         : "1 byte (uint8 or bool)";
        PyErr_Format(PyExc_TypeError, "%s: items of %s expected, got format '%s' of %zd bytes",
                     name, want, a->view.format ? a->view.format : "B", a->view.itemsize);
        PyBuffer_Release(&a->view);
        return -1;
    }
    a->n = a->view.len / a->view.itemsize;
    return 0;
}

#define F64(a) ((double *)(a).view.buf)
#define I64(a) ((int64_t *)(a).view.buf)
#define U8(a) ((uint8_t *)(a).view.buf)

/* Gets `count` arrays (objects args[0..count-1], kinds[k] each); releases what it took on
   failure. */
static int arrs_get(PyObject *const *args, Arr *arrs, const char *kinds, const int *writable,
                    int count, const char *const *names) {
    for (int k = 0; k < count; k++) {
        if (arr_get(args[k], &arrs[k], kinds[k], writable[k], names[k]) < 0) {
            for (int m = 0; m < k; m++) PyBuffer_Release(&arrs[m].view);
            return -1;
        }
    }
    return 0;
}

/* n * c items (n >= 0 an array length, c a count from the caller): 0, or -1 with ValueError
   when c < 1 or the product overflows. */
static int items(Py_ssize_t n, Py_ssize_t c, Py_ssize_t *out, const char *what) {
    if (c < 1 || n < 0 || __builtin_mul_overflow(n, c, out)) {
        PyErr_Format(PyExc_ValueError, "%s: bad column count %zd", what, c);
        return -1;
    }
    return 0;
}

static void arrs_release(Arr *arrs, int count) {
    for (int k = 0; k < count; k++) PyBuffer_Release(&arrs[k].view);
}

static int need_len(const Arr *a, Py_ssize_t n, const char *name) {
    if (a->n != n) {
        PyErr_Format(PyExc_ValueError, "%s: %zd items expected, got %zd", name, n, a->n);
        return -1;
    }
    return 0;
}

static PyObject *bad_index(const char *what) {
    PyErr_Format(PyExc_ValueError, "%s: index out of range", what);
    return NULL;
}

/* ------------------------------------------------------------------------ ray marching
 * march(image, n_range, rows, lo, hi, c0, mask, n_disc, object_label, prefer, cell_m,
 *       found, near, depth)
 *
 * rays.select_runs over rays.radar_runs, without listing every run of every row: for ray r,
 * the runs of cells whose label is in `mask` (a 256-byte table) in row rows[r] of the image
 * that lie inside [lo[r], hi[r]] (a run [s, e) is inside when s <= hi and e - 1 >= lo).
 * prefer 0 ("first") takes the first such run; 1 ("nearest") the one whose part inside the
 * window is nearest to cell c0[r] (the first of equals). Cells of label object_label in the
 * first n_disc columns count as not in the mask (the clutter disc, relabelled NOISE by
 * ipm.radar_accumulation.without_clutter_disc). found/near/depth as in RadarRayHits.
 */
static PyObject *k_march(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 14) return PyErr_Format(PyExc_TypeError, "march takes 14 arguments");
    Py_ssize_t n_range = PyLong_AsSsize_t(args[1]);
    Py_ssize_t n_disc = PyLong_AsSsize_t(args[7]);
    long object_label = PyLong_AsLong(args[8]);
    long prefer = PyLong_AsLong(args[9]);
    double cell_m = PyFloat_AsDouble(args[10]);
    if (PyErr_Occurred()) return NULL;
    PyObject *arr_args[9] = {args[0], args[2], args[3], args[4], args[5], args[6], args[11],
                             args[12], args[13]};
    static const char kinds[] = "biiiibbff";
    static const int wr[9] = {0, 0, 0, 0, 0, 0, 1, 1, 1};
    static const char *const names[9] = {"image", "rows", "lo", "hi", "c0",
                                         "mask", "found", "near", "depth"};
    Arr a[9];
    if (arrs_get(arr_args, a, kinds, wr, 9, names) < 0) return NULL;
    const uint8_t *img = U8(a[0]), *mask = U8(a[5]);
    const int64_t *rows = I64(a[1]), *lo = I64(a[2]), *hi = I64(a[3]), *c0 = I64(a[4]);
    uint8_t *found = U8(a[6]);
    double *near = F64(a[7]), *depth = F64(a[8]);
    Py_ssize_t r_n = a[1].n;
    PyObject *ret = NULL;
    if (n_range <= 0 || a[0].n % n_range != 0) {
        PyErr_SetString(PyExc_ValueError, "march: image size is not a multiple of n_range");
        goto done;
    }
    if (a[5].n != 256) {
        PyErr_SetString(PyExc_ValueError, "march: mask must have 256 entries");
        goto done;
    }
    if (need_len(&a[2], r_n, "lo") || need_len(&a[3], r_n, "hi") || need_len(&a[4], r_n, "c0") ||
        need_len(&a[6], r_n, "found") || need_len(&a[7], r_n, "near") ||
        need_len(&a[8], r_n, "depth"))
        goto done;
    Py_ssize_t n_az = a[0].n / n_range;
    for (Py_ssize_t r = 0; r < r_n; r++) {
        int64_t row = rows[r], w_lo = lo[r], w_hi = hi[r], c_0 = c0[r];
        if (row < 0 || row >= n_az || w_lo < 0 || w_lo >= n_range || w_hi < 0 ||
            w_hi >= n_range || c_0 < 0 || c_0 >= n_range) {
            bad_index("march");
            goto done;
        }
        const uint8_t *cells = img + row * n_range;
#define IS_OBSTACLE(col) \
    (mask[cells[(col)]] && !((col) < n_disc && (long)cells[(col)] == object_label))
        int64_t best_s = -1, best_e = -1, best_key = INT64_MAX;
        int64_t p = w_lo;
        int64_t s;
        if (IS_OBSTACLE(p)) { /* the run holding the window's first cell */
            s = p;
            while (s > 0 && IS_OBSTACLE(s - 1)) s--;
        } else {
            s = p + 1;
            while (s <= w_hi && s < n_range && !IS_OBSTACLE(s)) s++;
            if (s > w_hi || s >= n_range) s = -1;
        }
        while (s >= 0 && s <= w_hi) {
            int64_t e = (s > p ? s : p) + 1;
            while (e < n_range && IS_OBSTACLE(e)) e++;
            if (prefer == 0) {
                best_s = s;
                best_e = e;
                break;
            }
            int64_t ca = s > w_lo ? s : w_lo;
            int64_t cb = (e - 1) < w_hi ? (e - 1) : w_hi;
            int64_t d1 = ca - c_0, d2 = c_0 - cb;
            int64_t key = d1 > d2 ? d1 : d2;
            if (key < 0) key = 0;
            if (key < best_key) {
                best_key = key;
                best_s = s;
                best_e = e;
            }
            /* the next run starts after a gap */
            s = e + 1;
            while (s <= w_hi && s < n_range && !IS_OBSTACLE(s)) s++;
            if (s > w_hi || s >= n_range) break;
        }
#undef IS_OBSTACLE
        if (best_s >= 0) {
            found[r] = 1;
            near[r] = (double)best_s * cell_m;
            depth[r] = (double)(best_e - best_s) * cell_m;
        } else {
            found[r] = 0;
            near[r] = NAN;
            depth[r] = 0.0;
        }
    }
    ret = Py_NewRef(Py_None);
done:
    arrs_release(a, 9);
    return ret;
}

/* ------------------------------------------------------------------------ contours
 * contour_extents(pts, theta_rad, counts, grid_deg, min_range_m,
 *                 g, rng, k0, k1, r_min, r_max, starts, cnt)
 *
 * polar.contour_extents after the arctangent (theta_rad, from NumPy; its degrees are taken here,
 * x * (180 / pi) as np.degrees takes them): the vertices (fwd, stbd interleaved in pts) of
 * the contours with counts > 0, one after the other; per contour its grid coordinates g (unwrapped
 * around its first vertex) and ranges rng, its bin range k0..k1 and range extent, its first
 * vertex and its vertex count (0 for one that gets no bins).
 */
static PyObject *k_contour_extents(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 13) return PyErr_Format(PyExc_TypeError, "contour_extents takes 13 arguments");
    double grid = PyFloat_AsDouble(args[3]);
    double min_range = PyFloat_AsDouble(args[4]);
    if (PyErr_Occurred()) return NULL;
    PyObject *arr_args[11] = {args[0], args[1], args[2],  args[5],  args[6], args[7],
                              args[8], args[9], args[10], args[11], args[12]};
    static const char kinds[] = "ffiffiiffii";
    static const int wr[11] = {0, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1};
    static const char *const names[11] = {"pts", "theta", "counts", "g", "rng", "k0",
                                          "k1",  "r_min", "r_max",  "starts", "cnt"};
    Arr a[11];
    if (arrs_get(arr_args, a, kinds, wr, 11, names) < 0) return NULL;
    const double *pts = F64(a[0]), *th = F64(a[1]);
    const int64_t *counts = I64(a[2]);
    double *g = F64(a[3]), *rng = F64(a[4]), *r_min = F64(a[7]), *r_max = F64(a[8]);
    int64_t *k0 = I64(a[5]), *k1 = I64(a[6]), *starts = I64(a[9]), *cnt = I64(a[10]);
    Py_ssize_t nv = a[1].n, n = a[2].n;
    PyObject *ret = NULL;
    if (need_len(&a[0], 2 * nv, "pts") || need_len(&a[3], nv, "g") || need_len(&a[4], nv, "rng"))
        goto done;
    for (int k = 5; k < 11; k++)
        if (need_len(&a[k], n, names[k])) goto done;
    int64_t v = 0;
    for (Py_ssize_t i = 0; i < n; i++) {
        int64_t c = counts[i];
        if (c <= 0) {
            k0[i] = 0;
            k1[i] = -1;
            r_min[i] = INFINITY;
            r_max[i] = -INFINITY;
            starts[i] = 0;
            cnt[i] = 0;
            continue;
        }
        if (c > nv - v) {
            bad_index("contour_extents");
            goto done;
        }
        double ref = th[v] * (180.0 / AF_PI); /* np.degrees */
        double g_lo = 0.0, g_hi = 0.0, r_lo = 0.0, r_hi = 0.0;
        for (int64_t q = v; q < v + c; q++) {
            double d = th[q] * (180.0 / AF_PI) - ref;
            double gq = (ref + (d - 360.0 * rint(d / 360.0)) + 180.0) / grid - 0.5;
            double x = pts[2 * q], y = pts[2 * q + 1];
            double rq = sqrt(x * x + y * y);
            g[q] = gq;
            rng[q] = rq;
            if (q == v) {
                g_lo = g_hi = gq;
                r_lo = r_hi = rq;
            } else {
                g_lo = np_min(g_lo, gq);
                g_hi = np_max(g_hi, gq);
                r_lo = np_min(r_lo, rq);
                r_hi = np_max(r_hi, rq);
            }
        }
        int bad = (r_lo < min_range) || ((g_hi - g_lo) * grid > 180.0);
        int64_t k0u = cast_i64(ceil(g_lo));
        int64_t k1u = wsub(cast_i64(ceil(g_hi)), 1);
        int none = bad || (k1u < k0u);
        k0[i] = none ? 0 : k0u;
        k1[i] = none ? -1 : k1u;
        r_min[i] = none ? INFINITY : r_lo;
        r_max[i] = none ? -INFINITY : r_hi;
        starts[i] = v;
        cnt[i] = bad ? 0 : c;
        v += c;
    }
    ret = Py_NewRef(Py_None);
done:
    arrs_release(a, 11);
    return ret;
}

/* rasterise(g, rng, starts, counts, k0, offsets, sel, r_in, r_out)
 *
 * polar.rasterise_contours' edge loop for the contours `sel`: every edge of a contour (the
 * last vertex joins the first) gives the bins its azimuth span crosses, the range there by
 * linear interpolation in azimuth, and the bin's interval takes the minimum and maximum of
 * those ranges. r_in/r_out are filled with +inf/-inf first (a bin no edge reaches keeps them);
 * afterwards r_in is clamped at 0 (all of it, as NumPy's np.maximum(r_in, 0.0)).
 */
static PyObject *k_rasterise(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 9) return PyErr_Format(PyExc_TypeError, "rasterise takes 9 arguments");
    static const char kinds[] = "ffiiiiiff";
    static const int wr[9] = {0, 0, 0, 0, 0, 0, 0, 1, 1};
    static const char *const names[9] = {"g",       "rng", "starts", "counts", "k0",
                                         "offsets", "sel", "r_in",   "r_out"};
    Arr a[9];
    if (arrs_get(args, a, kinds, wr, 9, names) < 0) return NULL;
    const double *g = F64(a[0]), *rng = F64(a[1]);
    const int64_t *starts = I64(a[2]), *counts = I64(a[3]), *k0 = I64(a[4]), *offsets = I64(a[5]),
                  *sel = I64(a[6]);
    double *r_in = F64(a[7]), *r_out = F64(a[8]);
    Py_ssize_t nv = a[0].n, n = a[2].n, total = a[7].n;
    PyObject *ret = NULL;
    if (need_len(&a[1], nv, "rng") || need_len(&a[3], n, "counts") || need_len(&a[4], n, "k0") ||
        need_len(&a[5], n + 1, "offsets") || need_len(&a[8], total, "r_out"))
        goto done;
    for (Py_ssize_t q = 0; q < total; q++) {
        r_in[q] = INFINITY;
        r_out[q] = -INFINITY;
    }
    for (Py_ssize_t si = 0; si < a[6].n; si++) {
        int64_t s = sel[si];
        if (s < 0 || s >= n) {
            bad_index("rasterise");
            goto done;
        }
        int64_t c = counts[s], v0 = starts[s];
        if (c <= 0) continue;
        if (v0 < 0 || c > nv - v0) {
            bad_index("rasterise");
            goto done;
        }
        /* the slot of bin k is base + k, wrapping round as NumPy's int64 arithmetic does */
        int64_t slot_lo = offsets[s], slot_hi = offsets[s + 1], base = wsub(slot_lo, k0[s]);
        if (slot_lo < 0 || slot_hi > total || slot_hi < slot_lo) {
            bad_index("rasterise");
            goto done;
        }
        for (int64_t e = 0; e < c; e++) {
            int64_t va = v0 + e, vb = (e == c - 1) ? v0 : va + 1;
            double ga = g[va], gb = g[vb], ra = rng[va], rb = rng[vb];
            int64_t lo = cast_i64(ceil(np_min(ga, gb)));
            int64_t nb = wsub(cast_i64(ceil(np_max(ga, gb))), lo);
            double dg = gb - ga;
            double slope = fabs(dg) > 1e-12 ? (rb - ra) / dg : 0.0;
            double intercept = ra - ga * slope;
            for (int64_t q = 0; q < nb; q++) {
                int64_t k = wadd(lo, q), slot = wadd(base, k);
                if (slot < slot_lo || slot >= slot_hi) {
                    bad_index("rasterise");
                    goto done;
                }
                double r = intercept + (double)k * slope;
                r_in[slot] = np_min(r_in[slot], r);
                r_out[slot] = np_max(r_out[slot], r);
            }
        }
    }
    for (Py_ssize_t q = 0; q < total; q++) r_in[q] = np_max(r_in[q], 0.0);
    ret = Py_NewRef(Py_None);
done:
    arrs_release(a, 9);
    return ret;
}

/* raster_layout(ext_k0, ext_k1, keep, k0, n_bins, offsets, sel) -> (total, n_sel)
 *
 * polar.rasterise_contours' layout: the contours that get bins (k1 >= k0, and keep[i] when
 * keep is not None), their first bin (0 for the others), bin counts, offsets (N + 1) and
 * indices (sel, the first n_sel entries).
 */
static PyObject *k_raster_layout(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 7) return PyErr_Format(PyExc_TypeError, "raster_layout takes 7 arguments");
    int use_keep = args[2] != Py_None;
    PyObject *arr_args[7] = {args[0], args[1], use_keep ? args[2] : args[0],
                             args[3], args[4],  args[5], args[6]};
    static const char kinds_k[] = "iibiiii", kinds_n[] = "iiiiiii";
    static const int wr[7] = {0, 0, 0, 1, 1, 1, 1};
    static const char *const names[7] = {"ext_k0", "ext_k1",  "keep", "k0",
                                         "n_bins", "offsets", "sel"};
    Arr a[7];
    if (arrs_get(arr_args, a, use_keep ? kinds_k : kinds_n, wr, 7, names) < 0) return NULL;
    const int64_t *ek0 = I64(a[0]), *ek1 = I64(a[1]);
    const uint8_t *keep = use_keep ? U8(a[2]) : NULL;
    int64_t *k0 = I64(a[3]), *nb = I64(a[4]), *off = I64(a[5]), *sel = I64(a[6]);
    Py_ssize_t n = a[0].n;
    PyObject *ret = NULL;
    if (need_len(&a[1], n, "ext_k1") || (use_keep && need_len(&a[2], n, "keep")) ||
        need_len(&a[3], n, "k0") || need_len(&a[4], n, "n_bins") ||
        need_len(&a[5], n + 1, "offsets") || need_len(&a[6], n, "sel"))
        goto done;
    int64_t total = 0;
    Py_ssize_t n_sel = 0;
    off[0] = 0;
    for (Py_ssize_t i = 0; i < n; i++) {
        int has = ek1[i] >= ek0[i] && (keep == NULL || keep[i]);
        k0[i] = has ? ek0[i] : 0;
        nb[i] = has ? wadd(wsub(ek1[i], ek0[i]), 1) : 0; /* wrapping as NumPy does */
        total = wadd(total, nb[i]);
        off[i + 1] = total;
        sel[n_sel] = i;
        n_sel += has;
    }
    ret = Py_BuildValue("Ln", (long long)total, n_sel);
done:
    arrs_release(a, 7);
    return ret;
}

/* ------------------------------------------------------------------------ strips
 * strip_extent(az, near, far, margin, columns, grid_deg, k_lo, cnt, r_min, r_max) -> int
 *
 * polar.shapes_from_strips, first half, for shapes of `columns` columns each in azimuth order:
 * each shape's first bin and bin count (a strip narrower than a bin covers the bin nearest to
 * it) and its range extent. Returns 1; -1 when a column has far < near (the caller raises);
 * 0, having written nothing that counts, when a shape's columns are not in azimuth order or an
 * azimuth lies beyond +-1024 deg (where NumPy's composite sort key of the second half could
 * order shapes differently): the caller then takes the NumPy path.
 */
static PyObject *k_strip_extent(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 10) return PyErr_Format(PyExc_TypeError, "strip_extent takes 10 arguments");
    Py_ssize_t c = PyLong_AsSsize_t(args[4]);
    double grid = PyFloat_AsDouble(args[5]);
    if (PyErr_Occurred()) return NULL;
    PyObject *arr_args[8] = {args[0], args[1], args[2], args[3], args[6], args[7], args[8], args[9]};
    static const char kinds[] = "ffffiiff";
    static const int wr[8] = {0, 0, 0, 0, 1, 1, 1, 1};
    static const char *const names[8] = {"az", "near", "far", "margin",
                                         "k_lo", "cnt", "r_min", "r_max"};
    Arr a[8];
    if (arrs_get(arr_args, a, kinds, wr, 8, names) < 0) return NULL;
    const double *az = F64(a[0]), *nr = F64(a[1]), *fr = F64(a[2]), *m = F64(a[3]);
    int64_t *k_lo = I64(a[4]), *cnt = I64(a[5]);
    double *r_min = F64(a[6]), *r_max = F64(a[7]);
    Py_ssize_t n = a[3].n, nc;
    PyObject *ret = NULL;
    if (items(n, c, &nc, "strip_extent") || need_len(&a[0], nc, "az") ||
        need_len(&a[1], nc, "near") || need_len(&a[2], nc, "far") || need_len(&a[4], n, "k_lo") ||
        need_len(&a[5], n, "cnt") || need_len(&a[6], n, "r_min") || need_len(&a[7], n, "r_max"))
        goto done;
    for (Py_ssize_t q = 0; q < nc; q++) {
        if (fr[q] < nr[q]) {
            ret = PyLong_FromLong(-1);
            goto done;
        }
    }
    if (isnan(grid)) { /* no bin centre to search for: the NumPy path (searchsorted of NaN) */
        ret = PyLong_FromLong(0);
        goto done;
    }
    for (Py_ssize_t q = 0; q < nc; q++) {
        /* out of azimuth order within its shape, or beyond +-1024 deg: not this path */
        if (!(fabs(az[q]) < 1024.0) || (q % c != 0 && !(az[q] >= az[q - 1]))) {
            ret = PyLong_FromLong(0);
            goto done;
        }
    }
    for (Py_ssize_t s = 0; s < n; s++) {
        Py_ssize_t fi = s * c, la = fi + c - 1;
        double g_lo = ((az[fi] - m[s]) + 180.0) / grid - 0.5;
        double g_hi = ((az[la] + m[s]) + 180.0) / grid - 0.5;
        int64_t lo = cast_i64(ceil(g_lo));
        int64_t hi = cast_i64(floor(g_hi));
        int64_t count = wadd(wsub(hi, lo), 1);
        if (count <= 0) { /* narrower than a bin: the bin nearest to it */
            lo = cast_i64(rint(0.5 * (g_lo + g_hi)));
            count = 1;
        }
        k_lo[s] = lo;
        cnt[s] = count;
        double rn = nr[fi], rx = fr[fi];
        for (Py_ssize_t q = fi + 1; q <= la; q++) {
            rn = np_min(rn, nr[q]);
            rx = np_max(rx, fr[q]);
        }
        r_min[s] = rn;
        r_max[s] = rx;
    }
    ret = PyLong_FromLong(1);
done:
    arrs_release(a, 8);
    return ret;
}

/* unwrap_rows(az, columns, out)
 *
 * core._strip_shapes' azimuths for objects that each make their own shape: every row of az
 * (N, C) unwrapped around its first column (core._unwrapped), then again around its own first
 * column as a group of one (out (N C)).
 */
static PyObject *k_unwrap_rows(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 3) return PyErr_Format(PyExc_TypeError, "unwrap_rows takes 3 arguments");
    Py_ssize_t c = PyLong_AsSsize_t(args[1]);
    if (PyErr_Occurred()) return NULL;
    PyObject *arr_args[2] = {args[0], args[2]};
    static const char kinds[] = "ff";
    static const int wr[2] = {0, 1};
    static const char *const names[2] = {"az", "out"};
    Arr a[2];
    if (arrs_get(arr_args, a, kinds, wr, 2, names) < 0) return NULL;
    const double *az = F64(a[0]);
    double *out = F64(a[1]);
    PyObject *ret = NULL;
    if (c < 1 || a[0].n % c != 0 || need_len(&a[1], a[0].n, "out")) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "unwrap_rows: bad shape");
        goto done;
    }
    for (Py_ssize_t i = 0; i < a[0].n / c; i++) {
        const double *row = az + i * c;
        double *o = out + i * c;
        double r0 = row[0];
        for (Py_ssize_t q = 0; q < c; q++) o[q] = r0 + wrap_180(row[q] - r0);
        double r1 = o[0];
        for (Py_ssize_t q = 0; q < c; q++) o[q] = r1 + wrap_180(o[q] - r1);
    }
    ret = Py_NewRef(Py_None);
done:
    arrs_release(a, 2);
    return ret;
}

/* strip_fill(az, near, far, k_lo, cnt, offsets, columns, grid_deg, r_in, r_out)
 *
 * polar.shapes_from_strips, second half: per bin of each shape, the bin centre's azimuth
 * (clamped to the shape's columns), the column pair around it (found as NumPy's searchsorted
 * over the composite key shape * 4096 + azimuth finds it) and the near and far ranges
 * interpolated between them.
 */
static PyObject *k_strip_fill(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 10) return PyErr_Format(PyExc_TypeError, "strip_fill takes 10 arguments");
    Py_ssize_t c = PyLong_AsSsize_t(args[6]);
    double grid = PyFloat_AsDouble(args[7]);
    if (PyErr_Occurred()) return NULL;
    PyObject *arr_args[8] = {args[0], args[1], args[2], args[3], args[4], args[5], args[8], args[9]};
    static const char kinds[] = "fffiiiff";
    static const int wr[8] = {0, 0, 0, 0, 0, 0, 1, 1};
    static const char *const names[8] = {"az", "near", "far", "k_lo",
                                         "cnt", "offsets", "r_in", "r_out"};
    Arr a[8];
    if (arrs_get(arr_args, a, kinds, wr, 8, names) < 0) return NULL;
    const double *az = F64(a[0]), *nr = F64(a[1]), *fr = F64(a[2]);
    const int64_t *k_lo = I64(a[3]), *cnt = I64(a[4]), *off = I64(a[5]);
    double *r_in = F64(a[6]), *r_out = F64(a[7]);
    Py_ssize_t n = a[3].n, total = a[6].n, nc;
    PyObject *ret = NULL;
    if (items(n, c, &nc, "strip_fill") || need_len(&a[0], nc, "az") ||
        need_len(&a[1], nc, "near") || need_len(&a[2], nc, "far") || need_len(&a[4], n, "cnt") ||
        need_len(&a[5], n + 1, "offsets") || need_len(&a[7], total, "r_out"))
        goto done;
    for (Py_ssize_t s = 0; s < n; s++) {
        Py_ssize_t fi = s * c, la = fi + c - 1;
        Py_ssize_t j_hi = la - 1 > fi ? la - 1 : fi;
        double key_s = (double)s * 4096.0;
        if (off[s] < 0 || off[s] > total || cnt[s] < 0 || cnt[s] > total - off[s]) {
            bad_index("strip_fill");
            goto done;
        }
        for (int64_t q = 0; q < cnt[s]; q++) {
            int64_t k = wadd(k_lo[s], q);
            double theta = -180.0 + ((double)k + 0.5) * grid;
            theta = np_min(np_max(theta, az[fi]), az[la]);
            double key_row = key_s + theta;
            Py_ssize_t j = fi - 1; /* the last column whose key is <= the bin's */
            while (j < la && key_s + az[j + 1] <= key_row) j++;
            if (j < fi) j = fi;
            if (j > j_hi) j = j_hi;
            Py_ssize_t j2 = j + 1 < la ? j + 1 : la;
            double az_j = az[j];
            double den = az[j2] - az_j;
            double w = den > 1e-12 ? (theta - az_j) / den : 0.0;
            w = np_min(np_max(w, 0.0), 1.0);
            r_in[off[s] + q] = nr[j] + w * (nr[j2] - nr[j]);
            r_out[off[s] + q] = fr[j] + w * (fr[j2] - fr[j]);
        }
    }
    ret = Py_NewRef(Py_None);
done:
    arrs_release(a, 8);
    return ret;
}

/* ------------------------------------------------------------------------ pairs, areas
 * extent_pairs(a_k0, a_k1, a_rmin, a_rmax, b_k0, b_k1, b_rmin, b_rmax, out_i, out_j) -> int
 *
 * polar.extent_pairs: the pairs (i, j), row by row, whose bin ranges and range extents
 * overlap (a shape with k1 < k0 has no bin and meets nothing). out_i/out_j hold len(a) *
 * len(b) items; returns how many pairs were written.
 */
static PyObject *k_extent_pairs(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 10) return PyErr_Format(PyExc_TypeError, "extent_pairs takes 10 arguments");
    static const char kinds[] = "iiffiiffii";
    static const int wr[10] = {0, 0, 0, 0, 0, 0, 0, 0, 1, 1};
    static const char *const names[10] = {"a_k0", "a_k1", "a_rmin", "a_rmax", "b_k0",
                                          "b_k1", "b_rmin", "b_rmax", "out_i", "out_j"};
    Arr a[10];
    if (arrs_get(args, a, kinds, wr, 10, names) < 0) return NULL;
    const int64_t *ak0 = I64(a[0]), *ak1 = I64(a[1]), *bk0 = I64(a[4]), *bk1 = I64(a[5]);
    const double *arn = F64(a[2]), *arx = F64(a[3]), *brn = F64(a[6]), *brx = F64(a[7]);
    int64_t *oi = I64(a[8]), *oj = I64(a[9]);
    Py_ssize_t na = a[0].n, nb = a[4].n, nab;
    PyObject *ret = NULL;
    if (__builtin_mul_overflow(na, nb, &nab)) {
        PyErr_SetString(PyExc_ValueError, "extent_pairs: too many pairs");
        goto done;
    }
    if (need_len(&a[1], na, "a_k1") || need_len(&a[2], na, "a_rmin") ||
        need_len(&a[3], na, "a_rmax") || need_len(&a[5], nb, "b_k1") ||
        need_len(&a[6], nb, "b_rmin") || need_len(&a[7], nb, "b_rmax") ||
        need_len(&a[8], nab, "out_i") || need_len(&a[9], nab, "out_j"))
        goto done;
    /* the b that can meet any a at all (inside the union of a's bin and range extents), in
       order: the pairs are then looked for among those only */
    int64_t u0 = INT64_MAX, u1 = INT64_MIN;
    double un = INFINITY, ux = -INFINITY;
    for (Py_ssize_t i = 0; i < na; i++) {
        if (ak1[i] < ak0[i]) continue;
        u0 = ak0[i] < u0 ? ak0[i] : u0;
        u1 = ak1[i] > u1 ? ak1[i] : u1;
        un = arn[i] < un ? arn[i] : un; /* a NaN extent meets nothing: it is never the bound */
        ux = arx[i] > ux ? arx[i] : ux;
    }
    int64_t *cand = PyMem_Malloc(sizeof(int64_t) * (size_t)(nb + 1));
    if (cand == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    Py_ssize_t nc = 0;
    for (Py_ssize_t j = 0; j < nb; j++) {
        int ok = (bk0[j] <= bk1[j]) & (u0 <= bk1[j]) & (bk0[j] <= u1) & (un <= brx[j]) &
                 (brn[j] <= ux);
        cand[nc] = j;
        nc += ok;
    }
    Py_ssize_t p = 0;
    for (Py_ssize_t i = 0; i < na; i++) {
        if (ak1[i] < ak0[i]) continue;
        const int64_t a0 = ak0[i], a1 = ak1[i];
        const double rn = arn[i], rx = arx[i];
        for (Py_ssize_t q = 0; q < nc; q++) {
            int64_t j = cand[q];
            if (a0 <= bk1[j] && bk0[j] <= a1 && rn <= brx[j] && brn[j] <= rx) {
                oi[p] = i;
                oj[p] = j;
                p++;
            }
        }
    }
    PyMem_Free(cand);
    ret = PyLong_FromSsize_t(p);
done:
    arrs_release(a, 10);
    return ret;
}

/* intersection_areas(a_k0, a_nb, a_off, a_rin, a_rout, b_k0, b_nb, b_off, b_rin, b_rout, i, j,
 *                    half_dtheta, out)
 *
 * polar.intersection_areas_m2: per pair, the sum over the bins both shapes cover of
 * half_dtheta * (r_hi^2 - r_lo^2) where the range intervals overlap, added up bin by bin in
 * order (as np.bincount adds its weights).
 */
static PyObject *k_intersection_areas(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 14)
        return PyErr_Format(PyExc_TypeError, "intersection_areas takes 14 arguments");
    double half = PyFloat_AsDouble(args[12]);
    if (PyErr_Occurred()) return NULL;
    PyObject *arr_args[13] = {args[0], args[1], args[2], args[3],  args[4],  args[5], args[6],
                              args[7], args[8], args[9], args[10], args[11], args[13]};
    static const char kinds[] = "iiiffiiiffiif";
    static const int wr[13] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1};
    static const char *const names[13] = {"a_k0", "a_nb", "a_off", "a_rin", "a_rout",
                                          "b_k0", "b_nb", "b_off", "b_rin", "b_rout",
                                          "i",    "j",    "out"};
    Arr a[13];
    if (arrs_get(arr_args, a, kinds, wr, 13, names) < 0) return NULL;
    const int64_t *ak0 = I64(a[0]), *anb = I64(a[1]), *aoff = I64(a[2]);
    const int64_t *bk0 = I64(a[5]), *bnb = I64(a[6]), *boff = I64(a[7]);
    const double *arin = F64(a[3]), *arout = F64(a[4]), *brin = F64(a[8]), *brout = F64(a[9]);
    const int64_t *pi = I64(a[10]), *pj = I64(a[11]);
    double *out = F64(a[12]);
    Py_ssize_t na = a[0].n, nb = a[5].n, np_ = a[10].n;
    PyObject *ret = NULL;
    if (need_len(&a[1], na, "a_nb") || need_len(&a[2], na + 1, "a_off") ||
        need_len(&a[4], a[3].n, "a_rout") || need_len(&a[6], nb, "b_nb") ||
        need_len(&a[7], nb + 1, "b_off") || need_len(&a[9], a[8].n, "b_rout") ||
        need_len(&a[11], np_, "j") || need_len(&a[12], np_, "out"))
        goto done;
    for (Py_ssize_t q = 0; q < np_; q++) {
        int64_t i = pi[q], j = pj[q];
        if (i < 0 || i >= na || j < 0 || j >= nb) {
            bad_index("intersection_areas");
            goto done;
        }
        /* k1 = k0 + n_bins - 1, wrapping as NumPy's does */
        int64_t a_hi = wsub(wadd(ak0[i], anb[i]), 1), b_hi = wsub(wadd(bk0[j], bnb[j]), 1);
        int64_t lo = ak0[i] > bk0[j] ? ak0[i] : bk0[j];
        int64_t hi = a_hi < b_hi ? a_hi : b_hi;
        double sum = 0.0;
        int64_t n_k = wadd(wsub(hi, lo), 1); /* NumPy's max(hi - lo + 1, 0), wrapping */
        if (n_k > 0) {
            /* where the bins start in each shape's intervals (wrapping as NumPy's index
               arithmetic does): all n_k of them inside the intervals */
            int64_t ia = wadd(wsub(aoff[i], ak0[i]), lo), jb = wadd(wsub(boff[j], bk0[j]), lo);
            if (ia < 0 || ia > a[3].n || n_k > a[3].n - ia || jb < 0 || jb > a[8].n ||
                n_k > a[8].n - jb) {
                bad_index("intersection_areas");
                goto done;
            }
            for (int64_t k = 0; k < n_k; k++) {
                double r_lo = np_max(arin[ia + k], brin[jb + k]);
                double r_hi = np_min(arout[ia + k], brout[jb + k]);
                sum += r_hi > r_lo ? (r_hi * r_hi - r_lo * r_lo) * half : 0.0 * half;
            }
        }
        out[q] = sum;
    }
    ret = Py_NewRef(Py_None);
done:
    arrs_release(a, 13);
    return ret;
}

/* ------------------------------------------------------------------------ small pieces
 * window_cells(az, lo_m, hi_m, start_m, row_deg, n_az, cell_m, last_cell, start_cap_m,
 *              rows, c_lo, c_hi, c0) -> bool
 *
 * rays.radar_runs' rows and rays.select_runs' window and start cells: each ray's image row
 * (its azimuth wrapped into [0, 360) as geometry.wrap_360 wraps it), its first and last window
 * cell and the cell its search starts from, clamped as NumPy clamps them. Returns False (the caller then
 * takes the NumPy path) where an input is NaN, whose cast to an integer C leaves undefined.
 */
static PyObject *k_window_cells(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 13) return PyErr_Format(PyExc_TypeError, "window_cells takes 13 arguments");
    double row_deg = PyFloat_AsDouble(args[4]);
    Py_ssize_t n_az = PyLong_AsSsize_t(args[5]);
    double cell = PyFloat_AsDouble(args[6]);
    Py_ssize_t last = PyLong_AsSsize_t(args[7]);
    double cap = PyFloat_AsDouble(args[8]);
    if (PyErr_Occurred()) return NULL;
    PyObject *arr_args[8] = {args[0], args[1], args[2], args[3], args[9], args[10], args[11],
                             args[12]};
    static const char kinds[] = "ffffiiii";
    static const int wr[8] = {0, 0, 0, 0, 1, 1, 1, 1};
    static const char *const names[8] = {"az",   "lo_m", "hi_m", "start_m",
                                         "rows", "c_lo", "c_hi", "c0"};
    Arr a[8];
    if (arrs_get(arr_args, a, kinds, wr, 8, names) < 0) return NULL;
    const double *az = F64(a[0]), *lo = F64(a[1]), *hi = F64(a[2]), *st = F64(a[3]);
    int64_t *rows = I64(a[4]), *c_lo = I64(a[5]), *c_hi = I64(a[6]), *c0 = I64(a[7]);
    Py_ssize_t n = a[0].n;
    PyObject *ret = NULL;
    if (n_az < 1) {
        PyErr_SetString(PyExc_ValueError, "window_cells: n_az must be positive");
        goto done;
    }
    for (int k = 1; k < 8; k++)
        if (need_len(&a[k], n, names[k])) goto done;
    double last_d = (double)last;
    for (Py_ssize_t r = 0; r < n; r++) {
        double w = np_remainder(az[r], 360.0);
        if (w >= 360.0) w = 0.0;
        double f = floor(w / row_deg);
        double x = np_min(np_max(floor(lo[r] / cell), 0.0), last_d);
        double y = np_min(np_max(floor(hi[r] / cell), 0.0), last_d);
        double z = floor(np_min(np_max(st[r], 0.0), cap) / cell);
        if (isnan(f) || isnan(x) || isnan(y) || isnan(z) || !(fabs(z) < 9.0e18) ||
            !(fabs(f) < 9.0e18)) {
            ret = Py_NewRef(Py_False);
            goto done;
        }
        int64_t row = (int64_t)f % (int64_t)n_az;
        rows[r] = row < 0 ? row + n_az : row; /* NumPy's % takes the sign of the divisor */
        int64_t a_lo = (int64_t)x, a_hi = (int64_t)y, a0 = (int64_t)z;
        a0 = a0 > a_lo ? a0 : a_lo;
        a0 = a0 < a_hi ? a0 : a_hi;
        c_lo[r] = a_lo;
        c_hi[r] = a_hi;
        c0[r] = a0;
    }
    ret = Py_NewRef(Py_True);
done:
    arrs_release(a, 8);
    return ret;
}

/* areas(n_bins, r_in, r_out, half_dtheta, out)
 *
 * PolarShapes.areas_m2: per shape, the sum over its bins of half_dtheta * (r_out^2 - r_in^2)
 * where r_out > r_in, added bin by bin (as np.bincount adds its weights).
 */
static PyObject *k_areas(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 5) return PyErr_Format(PyExc_TypeError, "areas takes 5 arguments");
    double half = PyFloat_AsDouble(args[3]);
    if (PyErr_Occurred()) return NULL;
    PyObject *arr_args[4] = {args[0], args[1], args[2], args[4]};
    static const char kinds[] = "ifff";
    static const int wr[4] = {0, 0, 0, 1};
    static const char *const names[4] = {"n_bins", "r_in", "r_out", "out"};
    Arr a[4];
    if (arrs_get(arr_args, a, kinds, wr, 4, names) < 0) return NULL;
    const int64_t *nb = I64(a[0]);
    const double *r_in = F64(a[1]), *r_out = F64(a[2]);
    double *out = F64(a[3]);
    Py_ssize_t n = a[0].n, total = a[1].n;
    PyObject *ret = NULL;
    if (need_len(&a[2], total, "r_out") || need_len(&a[3], n, "out")) goto done;
    Py_ssize_t q = 0;
    for (Py_ssize_t s = 0; s < n; s++) {
        if (nb[s] < 0 || nb[s] > total - q) {
            bad_index("areas");
            goto done;
        }
        double sum = 0.0;
        for (int64_t k = 0; k < nb[s]; k++, q++) {
            double ri = r_in[q], ro = r_out[q];
            sum += (ro > ri ? ro * ro - ri * ri : 0.0) * half;
        }
        out[s] = sum;
    }
    ret = Py_NewRef(Py_None);
done:
    arrs_release(a, 4);
    return ret;
}

/* occluder_far(az, found, hit_far, bottom, camera, columns, min_rows, out)
 *
 * core._occluder_far: per object b, the farthest far end of the radar obstacles hit by the
 * objects a of the same camera whose box bottom is lower in the image by more than min_rows
 * and whose azimuth span (widened by half a column spacing) meets b's; NaN where there is none.
 */
static PyObject *k_occluder_far(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 8) return PyErr_Format(PyExc_TypeError, "occluder_far takes 8 arguments");
    Py_ssize_t c = PyLong_AsSsize_t(args[5]);
    double min_rows = PyFloat_AsDouble(args[6]);
    if (PyErr_Occurred()) return NULL;
    PyObject *arr_args[6] = {args[0], args[1], args[2], args[3], args[4], args[7]};
    static const char kinds[] = "fbffif";
    static const int wr[6] = {0, 0, 0, 0, 0, 1};
    static const char *const names[6] = {"az", "found", "hit_far", "bottom", "camera", "out"};
    Arr a[6];
    if (arrs_get(arr_args, a, kinds, wr, 6, names) < 0) return NULL;
    const double *az = F64(a[0]), *hit_far = F64(a[2]), *bottom = F64(a[3]);
    const uint8_t *found = U8(a[1]);
    const int64_t *cam = I64(a[4]);
    double *out = F64(a[5]);
    Py_ssize_t k = a[3].n, kc;
    PyObject *ret = NULL;
    double *buf = NULL;
    if (items(k, c, &kc, "occluder_far") || need_len(&a[0], kc, "az") ||
        need_len(&a[1], kc, "found") || need_len(&a[2], kc, "hit_far") || need_len(&a[4], k, "camera") ||
        need_len(&a[5], k, "out"))
        goto done;
    buf = PyMem_Malloc(sizeof(double) * (size_t)(4 * k + 1));
    if (buf == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    double *az_lo = buf, *az_hi = buf + k, *far_a = buf + 2 * k, *az_lo_a = buf + 3 * k;
    for (Py_ssize_t i = 0; i < k; i++) {
        const double *row = az + i * c;
        double lo_i = row[0], hi_i = row[0], far_i = found[i * c] ? hit_far[i * c] : -INFINITY;
        for (Py_ssize_t q = 1; q < c; q++) {
            lo_i = np_min(lo_i, row[q]);
            hi_i = np_max(hi_i, row[q]);
            far_i = np_max(far_i, found[i * c + q] ? hit_far[i * c + q] : -INFINITY);
        }
        if (c > 1) {
            double half = 0.5 * (hi_i - lo_i) / (double)(c - 1);
            lo_i = lo_i - half;
            hi_i = hi_i + half;
        }
        az_lo[i] = lo_i;
        az_hi[i] = hi_i;
        far_a[i] = far_i;
        az_lo_a[i] = far_i > -INFINITY ? lo_i : INFINITY;
    }
    for (Py_ssize_t b = 0; b < k; b++) {
        double occ = -INFINITY, bound = bottom[b] + min_rows;
        for (Py_ssize_t i = 0; i < k; i++) {
            int claim = bottom[i] > bound && cam[i] == cam[b] && az_lo_a[i] <= az_hi[b] &&
                        az_lo[b] <= az_hi[i];
            occ = np_max(occ, claim ? far_a[i] : -INFINITY);
        }
        out[b] = occ > -INFINITY ? occ : NAN;
    }
    ret = Py_NewRef(Py_None);
done:
    PyMem_Free(buf);
    arrs_release(a, 6);
    return ret;
}

/* clutter_disc_columns(image, n_range, row_stride, n_cols, ring_fraction, object_label) -> int
 *
 * ipm.radar_accumulation.clutter_disc_columns of image[::row_stride, :n_cols]: the share of
 * the rows with label object_label in each column, the last column where it is above
 * ring_fraction, and from there the first column where it is below a quarter of that.
 */
static PyObject *k_clutter_disc_columns(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 6)
        return PyErr_Format(PyExc_TypeError, "clutter_disc_columns takes 6 arguments");
    Py_ssize_t n_range = PyLong_AsSsize_t(args[1]);
    Py_ssize_t stride = PyLong_AsSsize_t(args[2]);
    Py_ssize_t n_cols = PyLong_AsSsize_t(args[3]);
    double frac = PyFloat_AsDouble(args[4]);
    long object_label = PyLong_AsLong(args[5]);
    if (PyErr_Occurred()) return NULL;
    Arr img;
    static const char *const names[1] = {"image"};
    static const char kinds[] = "b";
    static const int wr[1] = {0};
    if (arrs_get(args, &img, kinds, wr, 1, names) < 0) return NULL;
    PyObject *ret = NULL;
    uint32_t *hits = NULL; /* counts of at most n_azimuth rows: far below 2^32 */
    if (n_range == 0 && img.n == 0 && n_cols == 0) { /* (N, 0): no column, no disc */
        ret = PyLong_FromLong(0);
        goto done;
    }
    if (n_range <= 0 || img.n % n_range != 0 || stride < 1 || n_cols < 0 || n_cols > n_range ||
        img.n / n_range > (Py_ssize_t)UINT32_MAX) {
        PyErr_SetString(PyExc_ValueError, "clutter_disc_columns: bad image shape or columns");
        goto done;
    }
    if (!(frac > 0.0) || n_cols == 0 || object_label < 0 || object_label > 255) {
        ret = PyLong_FromLong(0); /* (a label no uint8 cell can hold covers nothing) */
        goto done;
    }
    hits = PyMem_Calloc((size_t)n_cols, sizeof(uint32_t));
    if (hits == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    const uint8_t *cells = U8(img);
    Py_ssize_t n_az = img.n / n_range, rows = 0;
    for (Py_ssize_t r = 0; r < n_az; r += stride, rows++) {
        const uint8_t *row = cells + r * n_range;
        const uint8_t label = (uint8_t)object_label;
        for (Py_ssize_t q = 0; q < n_cols; q++) hits[q] += (uint32_t)(row[q] == label);
    }
    double denom = (double)(rows > 1 ? rows : 1);
    Py_ssize_t last = -1;
    for (Py_ssize_t q = 0; q < n_cols; q++)
        if ((double)hits[q] / denom > frac) last = q;
    if (last < 0) {
        ret = PyLong_FromLong(0);
        goto done;
    }
    double fade = 0.25 * frac;
    Py_ssize_t q = last;
    while (q < n_cols && !((double)hits[q] / denom < fade)) q++;
    ret = PyLong_FromSsize_t(q); /* last + offset of the first sparse column, or n_cols */
done:
    PyMem_Free(hits);
    arrs_release(&img, 1);
    return ret;
}

/* polyval(coeffs, u, width, out)
 *
 * AzimuthModel.azimuth_deg without its v terms: np.polyval(coeffs, 2 u / width - 1), Horner's
 * rule from y = 0 as NumPy runs it.
 */
static PyObject *k_polyval(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 4) return PyErr_Format(PyExc_TypeError, "polyval takes 4 arguments");
    double width = PyFloat_AsDouble(args[2]);
    if (PyErr_Occurred()) return NULL;
    PyObject *arr_args[3] = {args[0], args[1], args[3]};
    static const char kinds[] = "fff";
    static const int wr[3] = {0, 0, 1};
    static const char *const names[3] = {"coeffs", "u", "out"};
    Arr a[3];
    if (arrs_get(arr_args, a, kinds, wr, 3, names) < 0) return NULL;
    const double *cf = F64(a[0]), *u = F64(a[1]);
    double *out = F64(a[2]);
    Py_ssize_t n = a[1].n, m = a[0].n;
    PyObject *ret = NULL;
    if (need_len(&a[2], n, "out")) goto done;
    for (Py_ssize_t i = 0; i < n; i++) {
        double s = 2.0 * u[i] / width - 1.0;
        double y = 0.0;
        for (Py_ssize_t q = 0; q < m; q++) y = y * s + cf[q];
        out[i] = y;
    }
    ret = Py_NewRef(Py_None);
done:
    arrs_release(a, 3);
    return ret;
}

/* pair_scores(inter, area_a, area_b, i, j, s_out, u_out)
 *
 * core.pair_scores with the overlap score for pairs (i, j): s = |A & B| / min(|A|, |B|) and
 * u = |A & B| / |A | B| (0 where the denominator is not positive), both clamped to [0, 1].
 */
static PyObject *k_pair_scores(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 7) return PyErr_Format(PyExc_TypeError, "pair_scores takes 7 arguments");
    static const char kinds[] = "fffiiff";
    static const int wr[7] = {0, 0, 0, 0, 0, 1, 1};
    static const char *const names[7] = {"inter", "area_a", "area_b", "i", "j", "s", "u"};
    Arr a[7];
    if (arrs_get(args, a, kinds, wr, 7, names) < 0) return NULL;
    const double *inter = F64(a[0]), *aa = F64(a[1]), *ab = F64(a[2]);
    const int64_t *pi = I64(a[3]), *pj = I64(a[4]);
    double *so = F64(a[5]), *uo = F64(a[6]);
    Py_ssize_t p = a[0].n;
    PyObject *ret = NULL;
    if (need_len(&a[3], p, "i") || need_len(&a[4], p, "j") || need_len(&a[5], p, "s") ||
        need_len(&a[6], p, "u"))
        goto done;
    for (Py_ssize_t q = 0; q < p; q++) {
        int64_t i = pi[q], j = pj[q];
        if (i < 0 || i >= a[1].n || j < 0 || j >= a[2].n) {
            bad_index("pair_scores");
            goto done;
        }
        double x = np_max(inter[q], 0.0);
        double union_ = aa[i] + ab[j] - x;
        double iou = union_ > 0 ? x / union_ : 0.0;
        double small = np_min(aa[i], ab[j]);
        double sc = small > 0 ? x / small : 0.0;
        so[q] = np_min(np_max(sc, 0.0), 1.0);
        uo[q] = np_min(np_max(iou, 0.0), 1.0);
    }
    ret = Py_NewRef(Py_None);
done:
    arrs_release(a, 7);
    return ret;
}

/* live_columns(j, s, min_score, col) -> int
 *
 * The radar objects some pair scores at least min_score with, numbered in order: col[r] is
 * that number (-1 for the others; col comes filled with -1). Returns how many there are.
 */
static PyObject *k_live_columns(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 4) return PyErr_Format(PyExc_TypeError, "live_columns takes 4 arguments");
    double min_score = PyFloat_AsDouble(args[2]);
    if (PyErr_Occurred()) return NULL;
    PyObject *arr_args[3] = {args[0], args[1], args[3]};
    static const char kinds[] = "ifi";
    static const int wr[3] = {0, 0, 1};
    static const char *const names[3] = {"j", "s", "col"};
    Arr a[3];
    if (arrs_get(arr_args, a, kinds, wr, 3, names) < 0) return NULL;
    const int64_t *pj = I64(a[0]);
    const double *sc = F64(a[1]);
    int64_t *col = I64(a[2]);
    Py_ssize_t p = a[0].n, r = a[2].n;
    PyObject *ret = NULL;
    if (need_len(&a[1], p, "s")) goto done;
    for (Py_ssize_t q = 0; q < p; q++) {
        if (pj[q] < 0 || pj[q] >= r) {
            bad_index("live_columns");
            goto done;
        }
        if (sc[q] >= min_score) col[pj[q]] = 0;
    }
    Py_ssize_t n = 0;
    for (Py_ssize_t k = 0; k < r; k++)
        if (col[k] == 0) col[k] = n++;
        else col[k] = -1;
    ret = PyLong_FromSsize_t(n);
done:
    arrs_release(a, 3);
    return ret;
}

/* scatter_live(i, j, s, u, col, n_live, sub, iou_sub)
 *
 * sub[i, col[j]] = s and iou_sub[i, col[j]] = u for the pairs whose radar object is live
 * (col[j] >= 0); sub and iou_sub are (rows, n_live), zero-filled.
 */
static PyObject *k_scatter_live(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 8) return PyErr_Format(PyExc_TypeError, "scatter_live takes 8 arguments");
    Py_ssize_t n_live = PyLong_AsSsize_t(args[5]);
    if (PyErr_Occurred()) return NULL;
    PyObject *arr_args[7] = {args[0], args[1], args[2], args[3], args[4], args[6], args[7]};
    static const char kinds[] = "iiffiff";
    static const int wr[7] = {0, 0, 0, 0, 0, 1, 1};
    static const char *const names[7] = {"i", "j", "s", "u", "col", "sub", "iou_sub"};
    Arr a[7];
    if (arrs_get(arr_args, a, kinds, wr, 7, names) < 0) return NULL;
    const int64_t *pi = I64(a[0]), *pj = I64(a[1]), *col = I64(a[4]);
    const double *sc = F64(a[2]), *uu = F64(a[3]);
    double *sub = F64(a[5]), *isub = F64(a[6]);
    Py_ssize_t p = a[0].n;
    PyObject *ret = NULL;
    if (n_live < 0 || need_len(&a[1], p, "j") || need_len(&a[2], p, "s") ||
        need_len(&a[3], p, "u") || need_len(&a[6], a[5].n, "iou_sub") ||
        (n_live > 0 && a[5].n % n_live != 0))
        goto done_len;
    Py_ssize_t rows = n_live > 0 ? a[5].n / n_live : 0;
    for (Py_ssize_t q = 0; q < p; q++) {
        int64_t j = pj[q];
        if (j < 0 || j >= a[4].n) {
            bad_index("scatter_live");
            goto done;
        }
        int64_t c = col[j];
        if (c < 0) continue;
        int64_t i = pi[q];
        if (i < 0 || i >= rows || c >= n_live) {
            bad_index("scatter_live");
            goto done;
        }
        sub[i * n_live + c] = sc[q];
        isub[i * n_live + c] = uu[q];
    }
    ret = Py_NewRef(Py_None);
    goto done;
done_len:
    if (!PyErr_Occurred())
        PyErr_SetString(PyExc_ValueError, "scatter_live: the matrices do not have n_live columns");
done:
    arrs_release(a, 7);
    return ret;
}

/* ------------------------------------------------------------------------ camera rays
 * box_pixels(boxes, columns, bottom_offset_px, heights, u, v, uv)
 *
 * rays.frame_box_rays' pixels: per box (u0, v0, u1, v1) the column_samples u (N, C), the
 * contact row v = v1 - bottom_offset_px (N, C) and the pixels uv (N C, 2) with v clamped to
 * [0, heights[box]].
 */
static PyObject *k_box_pixels(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 7) return PyErr_Format(PyExc_TypeError, "box_pixels takes 7 arguments");
    Py_ssize_t c = PyLong_AsSsize_t(args[1]);
    double offset = PyFloat_AsDouble(args[2]);
    if (PyErr_Occurred()) return NULL;
    PyObject *arr_args[5] = {args[0], args[3], args[4], args[5], args[6]};
    static const char kinds[] = "fffff";
    static const int wr[5] = {0, 0, 1, 1, 1};
    static const char *const names[5] = {"boxes", "heights", "u", "v", "uv"};
    Arr a[5];
    if (arrs_get(arr_args, a, kinds, wr, 5, names) < 0) return NULL;
    const double *bx = F64(a[0]), *hts = F64(a[1]);
    double *u = F64(a[2]), *v = F64(a[3]), *uv = F64(a[4]);
    Py_ssize_t n = a[1].n, nc, nc2;
    PyObject *ret = NULL;
    if (items(n, c, &nc, "box_pixels") || items(nc, 2, &nc2, "box_pixels") ||
        need_len(&a[0], 4 * n, "boxes") || need_len(&a[2], nc, "u") || need_len(&a[3], nc, "v") ||
        need_len(&a[4], nc2, "uv"))
        goto done;
    for (Py_ssize_t i = 0; i < n; i++) {
        double u0 = bx[4 * i], u1 = np_max(bx[4 * i + 2], u0 + 1.0);
        double vb = bx[4 * i + 3] - offset;
        double vc = np_min(np_max(vb, 0.0), hts[i]);
        for (Py_ssize_t q = 0; q < c; q++) {
            double t = ((double)q + 0.5) / (double)c;
            double uq = u0 + t * (u1 - u0);
            u[i * c + q] = uq;
            v[i * c + q] = vb;
            uv[2 * (i * c + q)] = uq;
            uv[2 * (i * c + q) + 1] = vc;
        }
    }
    ret = Py_NewRef(Py_None);
done:
    arrs_release(a, 5);
    return ret;
}

/* grid_cells(uv, run_sizes, run_nu, run_nv, step_px, idx, w)
 *
 * rays.pixel_rays_batch's bilinear set-up: per pixel the four corner nodes of its cell in its
 * lens's ray grid (idx (4, n): row * nu + col) and their weights (w (4, n)); pixels come in
 * runs of one lens each (run_sizes, with that lens's grid nu x nv). Returns False for a NaN
 * pixel (NumPy casts it to some cell; the caller then takes that path).
 */
static PyObject *k_grid_cells(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 7) return PyErr_Format(PyExc_TypeError, "grid_cells takes 7 arguments");
    double step = PyFloat_AsDouble(args[4]);
    if (PyErr_Occurred()) return NULL;
    PyObject *arr_args[6] = {args[0], args[1], args[2], args[3], args[5], args[6]};
    static const char kinds[] = "fiiiif";
    static const int wr[6] = {0, 0, 0, 0, 1, 1};
    static const char *const names[6] = {"uv", "run_sizes", "run_nu", "run_nv", "idx", "w"};
    Arr a[6];
    if (arrs_get(arr_args, a, kinds, wr, 6, names) < 0) return NULL;
    const double *uv = F64(a[0]);
    const int64_t *rs = I64(a[1]), *rnu = I64(a[2]), *rnv = I64(a[3]);
    int64_t *idx = I64(a[4]);
    double *w = F64(a[5]);
    Py_ssize_t n = a[0].n / 2, runs = a[1].n;
    PyObject *ret = NULL;
    if (need_len(&a[0], 2 * n, "uv") || need_len(&a[2], runs, "run_nu") ||
        need_len(&a[3], runs, "run_nv") || need_len(&a[4], 4 * n, "idx") ||
        need_len(&a[5], 4 * n, "w"))
        goto done;
    double inv = 1.0 / step;
    Py_ssize_t at = 0;
    for (Py_ssize_t k = 0; k < runs; k++) {
        /* read once: idx may be the very array run_sizes is (its writes must not move the
           run's end) */
        const int64_t size = rs[k], nu = rnu[k];
        if (size < 0 || size > n - at) {
            bad_index("grid_cells");
            goto done;
        }
        double u_max = (double)nu - 1.000001, v_max = (double)rnv[k] - 1.000001;
        for (Py_ssize_t q = at; q < at + size; q++) {
            double gu = np_min(np_max(uv[2 * q] * inv, 0.0), u_max);
            double gv = np_min(np_max(uv[2 * q + 1] * inv, 0.0), v_max);
            if (isnan(gu) || isnan(gv)) { /* no cell: the caller takes the NumPy path */
                ret = Py_NewRef(Py_False);
                goto done;
            }
            int64_t iu = (int64_t)gu, iv = (int64_t)gv;
            double fu = gu - (double)iu, fv = gv - (double)iv;
            double ru = 1.0 - fu, rv = 1.0 - fv;
            int64_t i0 = iv * nu + iu;
            idx[q] = i0;
            idx[n + q] = i0 + 1;
            idx[2 * n + q] = i0 + nu;
            idx[3 * n + q] = i0 + nu + 1;
            w[q] = ru * rv;
            w[n + q] = fu * rv;
            w[2 * n + q] = ru * fv;
            w[3 * n + q] = fu * fv;
        }
        at += size;
    }
    if (at != n) {
        PyErr_SetString(PyExc_ValueError, "grid_cells: the runs do not add up to the pixels");
        goto done;
    }
    ret = Py_NewRef(Py_True);
done:
    arrs_release(a, 6);
    return ret;
}

/* blend(node_dirs, w, d)
 *
 * d = node_dirs[0] w[0] + node_dirs[1] w[1] + node_dirs[2] w[2] + node_dirs[3] w[3], added in
 * that order, for node_dirs (4, n, 3), w (4, n), d (n, 3); then each row of d divided by its
 * norm, the squares added in order as rays.pixel_rays_batch adds them.
 */
static PyObject *k_blend(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 3) return PyErr_Format(PyExc_TypeError, "blend takes 3 arguments");
    static const char kinds[] = "fff";
    static const int wr[3] = {0, 0, 1};
    static const char *const names[3] = {"node_dirs", "w", "d"};
    Arr a[3];
    if (arrs_get(args, a, kinds, wr, 3, names) < 0) return NULL;
    const double *nd = F64(a[0]), *w = F64(a[1]);
    double *d = F64(a[2]);
    Py_ssize_t n = a[1].n / 4;
    PyObject *ret = NULL;
    if (need_len(&a[1], 4 * n, "w") || need_len(&a[0], 12 * n, "node_dirs") ||
        need_len(&a[2], 3 * n, "d"))
        goto done;
    for (Py_ssize_t q = 0; q < n; q++) {
        double *dq = d + 3 * q;
        for (int k = 0; k < 3; k++) {
            double c0 = nd[3 * q + k] * w[q];
            double c1 = nd[3 * (n + q) + k] * w[n + q];
            double c2 = nd[3 * (2 * n + q) + k] * w[2 * n + q];
            double c3 = nd[3 * (3 * n + q) + k] * w[3 * n + q];
            dq[k] = ((c0 + c1) + c2) + c3;
        }
        double norm = sqrt((dq[0] * dq[0] + dq[1] * dq[1]) + dq[2] * dq[2]);
        dq[0] = dq[0] / norm;
        dq[1] = dq[1] / norm;
        dq[2] = dq[2] / norm;
    }
    ret = Py_NewRef(Py_None);
done:
    arrs_release(a, 3);
    return ret;
}

/* gather_nodes(dirs, done, idx, at, size, node_dirs) -> bool
 *
 * The rays of the grid nodes idx[:, at:at + size] (idx (4, n)) from a lens's node cache (dirs
 * (M, 3), done (M,)) into node_dirs[:, at:at + size] (node_dirs (4, n, 3)). Returns False,
 * having copied nothing that counts, when a node is not in the cache yet.
 */
static PyObject *k_gather_nodes(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 6) return PyErr_Format(PyExc_TypeError, "gather_nodes takes 6 arguments");
    Py_ssize_t at = PyLong_AsSsize_t(args[3]);
    Py_ssize_t size = PyLong_AsSsize_t(args[4]);
    if (PyErr_Occurred()) return NULL;
    PyObject *arr_args[4] = {args[0], args[1], args[2], args[5]};
    static const char kinds[] = "fbif";
    static const int wr[4] = {0, 0, 0, 1};
    static const char *const names[4] = {"dirs", "done", "idx", "node_dirs"};
    Arr a[4];
    if (arrs_get(arr_args, a, kinds, wr, 4, names) < 0) return NULL;
    const double *dirs = F64(a[0]);
    const uint8_t *done_ = U8(a[1]);
    const int64_t *idx = I64(a[2]);
    double *nd = F64(a[3]);
    Py_ssize_t m = a[1].n, n = a[2].n / 4;
    PyObject *ret = NULL;
    if (need_len(&a[0], 3 * m, "dirs") || need_len(&a[2], 4 * n, "idx") ||
        need_len(&a[3], 12 * n, "node_dirs") || at < 0 || size < 0 || at > n || size > n - at) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "gather_nodes: bad run");
        goto done;
    }
    for (int k = 0; k < 4; k++) {
        for (Py_ssize_t q = at; q < at + size; q++) {
            int64_t node = idx[k * n + q];
            if (node < 0 || node >= m) {
                bad_index("gather_nodes");
                goto done;
            }
            if (!done_[node]) {
                ret = Py_NewRef(Py_False);
                goto done;
            }
            const double *src = dirs + 3 * node;
            double *dst = nd + 3 * (k * n + q);
            dst[0] = src[0];
            dst[1] = src[1];
            dst[2] = src[2];
        }
    }
    ret = Py_NewRef(Py_True);
done:
    arrs_release(a, 4);
    return ret;
}

/* sea_ranges(d, foot, columns, max_range_m, z_cam, z_lo, z_hi)
 *
 * rays.frame_box_rays' sea-plane intersection: d (3 attitudes, 3, N C) are the vessel-frame
 * rays at the pitch, lowered and raised; foot (N, 3) each box's camera position. z_cam is the
 * range at the pitch (NaN above the horizon or beyond max_range_m), z_lo/z_hi the nearer and
 * farther of the other two (max_range_m for a ray that misses the sea).
 */
static PyObject *k_sea_ranges(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 7) return PyErr_Format(PyExc_TypeError, "sea_ranges takes 7 arguments");
    Py_ssize_t c = PyLong_AsSsize_t(args[2]);
    double max_r = PyFloat_AsDouble(args[3]);
    if (PyErr_Occurred()) return NULL;
    PyObject *arr_args[5] = {args[0], args[1], args[4], args[5], args[6]};
    static const char kinds[] = "fffff";
    static const int wr[5] = {0, 0, 1, 1, 1};
    static const char *const names[5] = {"d", "foot", "z_cam", "z_lo", "z_hi"};
    Arr a[5];
    if (arrs_get(arr_args, a, kinds, wr, 5, names) < 0) return NULL;
    const double *d = F64(a[0]), *foot = F64(a[1]);
    double *zc = F64(a[2]), *zl = F64(a[3]), *zh = F64(a[4]);
    Py_ssize_t nb = a[1].n / 3, m, m9;
    PyObject *ret = NULL;
    if (items(nb, c, &m, "sea_ranges") || items(m, 9, &m9, "sea_ranges") ||
        need_len(&a[1], 3 * nb, "foot") || need_len(&a[0], m9, "d") ||
        need_len(&a[2], m, "z_cam") || need_len(&a[3], m, "z_lo") || need_len(&a[4], m, "z_hi"))
        goto done;
    for (Py_ssize_t q = 0; q < m; q++) {
        const double *f = foot + 3 * (q / c);
        double z[3];
        for (int att = 0; att < 3; att++) {
            const double *da = d + att * 3 * m;
            double dz = da[2 * m + q];
            double t = dz > 1e-9 ? f[2] / dz : NAN;
            double fwd = da[q] * t + f[0];
            double stbd = da[m + q] * t + f[1];
            z[att] = sqrt(fwd * fwd + stbd * stbd);
        }
        zc[q] = z[0] <= max_r ? z[0] : NAN;
        double za = isnan(z[1]) ? max_r : np_min(z[1], max_r);
        double zb = isnan(z[2]) ? max_r : np_min(z[2], max_r);
        zl[q] = np_min(za, zb);
        zh[q] = np_max(za, zb);
    }
    ret = Py_NewRef(Py_None);
done:
    arrs_release(a, 5);
    return ret;
}

/* ------------------------------------------------------------------------ error columns
 * error_windows(z_cam, z_lo, z_hi, pad_m, start, lo, hi)
 *
 * core._error_columns' search: where each ray's search starts (the camera range, or the near
 * bound above the horizon) and its window, the range bounds widened by pad_m.
 */
static PyObject *k_error_windows(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 7) return PyErr_Format(PyExc_TypeError, "error_windows takes 7 arguments");
    double pad = PyFloat_AsDouble(args[3]);
    if (PyErr_Occurred()) return NULL;
    PyObject *arr_args[6] = {args[0], args[1], args[2], args[4], args[5], args[6]};
    static const char kinds[] = "ffffff";
    static const int wr[6] = {0, 0, 0, 1, 1, 1};
    static const char *const names[6] = {"z_cam", "z_lo", "z_hi", "start", "lo", "hi"};
    Arr a[6];
    if (arrs_get(arr_args, a, kinds, wr, 6, names) < 0) return NULL;
    const double *zc = F64(a[0]), *zl = F64(a[1]), *zh = F64(a[2]);
    double *st = F64(a[3]), *lo = F64(a[4]), *hi = F64(a[5]);
    Py_ssize_t n = a[0].n;
    PyObject *ret = NULL;
    for (int k = 1; k < 6; k++)
        if (need_len(&a[k], n, names[k])) goto done;
    for (Py_ssize_t q = 0; q < n; q++) {
        st[q] = isnan(zc[q]) ? zl[q] : zc[q];
        lo[q] = zl[q] - pad;
        hi[q] = zh[q] + pad;
    }
    ret = Py_NewRef(Py_None);
done:
    arrs_release(a, 6);
    return ret;
}

/* occlusion_windows(occ, cell_m, z_cam, z_lo, lo, hi, start, redo, lo2, hi2, start2) -> count
 *
 * core._error_columns' second pass, its windows: for each object i with a finite occ[i] (the
 * far end of its occluder; in order, listed in redo), bound = occ[i] + cell_m, and on each of
 * its C columns z_lo = max(z_lo, bound) and z_cam = max(z_cam, bound) (NaN stays NaN), in
 * place, and, one object after the other in lo2/hi2/start2: lo2 = max(lo, bound),
 * hi2 = max(hi, lo2), start2 = max(start, bound). occ has K items, the others K * C (redo K).
 */
static PyObject *k_occlusion_windows(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 11) return PyErr_Format(PyExc_TypeError, "occlusion_windows takes 11 arguments");
    double cell = PyFloat_AsDouble(args[1]);
    if (PyErr_Occurred()) return NULL;
    PyObject *arr_args[10] = {args[0], args[2], args[3], args[4], args[5],
                              args[6], args[7], args[8], args[9], args[10]};
    static const char kinds[] = "ffffffifff";
    static const int wr[10] = {0, 1, 1, 0, 0, 0, 1, 1, 1, 1};
    static const char *const names[10] = {"occ",   "z_cam", "z_lo", "lo",  "hi",
                                          "start", "redo",  "lo2",  "hi2", "start2"};
    Arr a[10];
    if (arrs_get(arr_args, a, kinds, wr, 10, names) < 0) return NULL;
    const double *occ = F64(a[0]), *lo = F64(a[3]), *hi = F64(a[4]), *st = F64(a[5]);
    double *zc = F64(a[1]), *zl = F64(a[2]), *lo2 = F64(a[7]), *hi2 = F64(a[8]),
           *st2 = F64(a[9]);
    int64_t *redo = I64(a[6]);
    Py_ssize_t k = a[0].n, kc = a[1].n;
    PyObject *ret = NULL;
    if (k == 0 ? kc != 0 : kc % k != 0) {
        PyErr_SetString(PyExc_ValueError, "occlusion_windows: z_cam is not K * C items");
        goto done;
    }
    for (int q = 2; q < 10; q++)
        if (need_len(&a[q], q == 6 ? k : kc, names[q])) goto done;
    Py_ssize_t c = k ? kc / k : 0, n_redo = 0;
    for (Py_ssize_t i = 0; i < k; i++) {
        if (!isfinite(occ[i])) continue;
        double bound = occ[i] + cell;
        for (Py_ssize_t q = 0; q < c; q++) {
            Py_ssize_t at = i * c + q, to = n_redo * c + q;
            zl[at] = np_max(zl[at], bound);
            zc[at] = isnan(zc[at]) ? NAN : np_max(zc[at], bound);
            lo2[to] = np_max(lo[at], bound);
            hi2[to] = np_max(hi[at], lo2[to]);
            st2[to] = np_max(st[at], bound);
        }
        redo[n_redo++] = i;
    }
    ret = PyLong_FromSsize_t(n_redo);
done:
    arrs_release(a, 10);
    return ret;
}

/* error_ranges(z_cam, z_lo, z_hi, found, z_r, depth, near, far)
 *
 * Eq. 8 per column (core._error_columns' end): where radar hit, the polygon spans the camera
 * range (or the radar's, above the horizon) and the radar obstacle with its depth; elsewhere
 * the camera's range bounds. near >= 0 and far >= near + 1 mm.
 */
static PyObject *k_error_ranges(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 8) return PyErr_Format(PyExc_TypeError, "error_ranges takes 8 arguments");
    static const char kinds[] = "fffbffff";
    static const int wr[8] = {0, 0, 0, 0, 0, 0, 1, 1};
    static const char *const names[8] = {"z_cam", "z_lo", "z_hi", "found",
                                         "z_r",   "depth", "near", "far"};
    Arr a[8];
    if (arrs_get(args, a, kinds, wr, 8, names) < 0) return NULL;
    const double *zc = F64(a[0]), *zl = F64(a[1]), *zh = F64(a[2]), *zr = F64(a[4]),
                 *dp = F64(a[5]);
    const uint8_t *found = U8(a[3]);
    double *near = F64(a[6]), *far = F64(a[7]);
    Py_ssize_t n = a[0].n;
    PyObject *ret = NULL;
    for (int k = 1; k < 8; k++)
        if (need_len(&a[k], n, names[k])) goto done;
    for (Py_ssize_t q = 0; q < n; q++) {
        double zcr = isnan(zc[q]) ? zr[q] : zc[q];
        double nq = found[q] ? np_min(zcr, zr[q]) : zl[q];
        double fq = found[q] ? np_max(zcr, zr[q]) + dp[q] : np_max(zh[q], zl[q]);
        nq = np_max(nq, 0.0);
        near[q] = nq;
        far[q] = np_max(fq, nq + 1e-3);
    }
    ret = Py_NewRef(Py_None);
done:
    arrs_release(a, 8);
    return ret;
}

/* The attribute names the output objects' kernels read from RadarObjects (interned at import) */
static PyObject *s_range_m, *s_azimuth_deg, *s_object_id;

/* A double from an attribute of `o` (a new reference is taken and dropped); -1 on error. */
static int attr_double(PyObject *o, PyObject *name, double *out) {
    PyObject *v = PyObject_GetAttr(o, name);
    if (v == NULL) return -1;
    *out = PyFloat_AsDouble(v);
    Py_DECREF(v);
    return (*out == -1.0 && PyErr_Occurred()) ? -1 : 0;
}

/* The radar objects `seq` (a tuple or list) and the uint8 flags `matched` of as many items:
   0 with *n_left the unmatched count, or -1 with an error. */
static int unmatched_count(PyObject *seq, const Arr *matched, Py_ssize_t *n_left) {
    if (!PyTuple_Check(seq) && !PyList_Check(seq)) {
        PyErr_SetString(PyExc_TypeError, "radar_objects must be a tuple or list");
        return -1;
    }
    if (need_len(matched, PySequence_Fast_GET_SIZE(seq), "matched")) return -1;
    Py_ssize_t left = 0;
    for (Py_ssize_t j = 0; j < matched->n; j++) left += U8(*matched)[j] == 0;
    *n_left = left;
    return 0;
}

/* object_columns(range_m, azimuth_deg, radar_objects, matched, rng, az)
 *
 * core.ObjectRecords.build's input columns: rows from the lists range_m and azimuth_deg (of
 * equal length), then one row per radar object not `matched` (its range_m and azimuth_deg
 * attributes, as ObjectRecords.add_radar_only lists them), azimuths wrapped into (-180, 180]
 * as geometry.wrap_180 does. rng and az must have as many items as there are rows.
 */
static PyObject *k_object_columns(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 6) return PyErr_Format(PyExc_TypeError, "object_columns takes 6 arguments");
    PyObject *rl = args[0], *al = args[1], *seq = args[2];
    if (!PyList_Check(rl) || !PyList_Check(al))
        return PyErr_Format(PyExc_TypeError, "object_columns: range_m and azimuth_deg must be lists");
    PyObject *arr_args[3] = {args[3], args[4], args[5]};
    static const char kinds[] = "bff";
    static const int wr[3] = {0, 1, 1};
    static const char *const names[3] = {"matched", "rng", "az"};
    Arr a[3];
    if (arrs_get(arr_args, a, kinds, wr, 3, names) < 0) return NULL;
    const uint8_t *matched = U8(a[0]);
    double *rng = F64(a[1]), *az = F64(a[2]);
    Py_ssize_t n_head = PyList_GET_SIZE(rl), n_left = 0;
    PyObject *ret = NULL;
    if (PyList_GET_SIZE(al) != n_head) {
        PyErr_SetString(PyExc_ValueError, "object_columns: range_m and azimuth_deg differ in length");
        goto done;
    }
    if (unmatched_count(seq, &a[0], &n_left) < 0) goto done;
    if (need_len(&a[1], n_head + n_left, "rng") || need_len(&a[2], n_head + n_left, "az"))
        goto done;
    for (Py_ssize_t i = 0; i < n_head; i++) {
        rng[i] = PyFloat_AsDouble(PyList_GET_ITEM(rl, i));
        az[i] = PyFloat_AsDouble(PyList_GET_ITEM(al, i));
        if (PyErr_Occurred()) goto done;
    }
    Py_ssize_t row = n_head;
    for (Py_ssize_t j = 0; j < a[0].n; j++) {
        if (matched[j]) continue;
        PyObject *o = PySequence_Fast_GET_ITEM(seq, j);
        if (attr_double(o, s_range_m, &rng[row]) < 0 ||
            attr_double(o, s_azimuth_deg, &az[row]) < 0)
            goto done;
        row++;
    }
    for (Py_ssize_t i = 0; i < row; i++) az[i] = wrap_180(az[i]);
    ret = Py_NewRef(Py_None);
done:
    arrs_release(a, 3);
    return ret;
}

/* fused_objects(cls, kinds, range_m, azimuth_deg, cos_a, sin_a, sin_h, cos_h, x0, y0,
 *               class_ids, refs, radar_ids, scores, radar_objects, matched, radar_only)
 *
 * core.ObjectRecords.build after its cosines and sines (taken from NumPy: cos_a/sin_a of the
 * wrapped azimuths, sin_h/cos_h of the heading): geometry.polar_to_vessel and vessel_to_map
 * in their order of operations, and the objects of type cls (FusedObject, a named tuple of 11
 * fields) made directly, instead of eleven lists zipped into tuple.__new__. The first rows
 * take their kind, class id, refs, radar id and score from the lists kinds, class_ids, refs,
 * radar_ids and scores (as they are); the rows after them are the radar objects not
 * `matched` (as object_columns lists them), with int(object_id) for radar id and the kind,
 * class id, refs and score of the 4-tuple radar_only. Returns the tuple of objects.
 */
#define FUSED_FIELDS 11
static PyObject *k_fused_objects(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 17) return PyErr_Format(PyExc_TypeError, "fused_objects takes 17 arguments");
    PyObject *cls = args[0], *seq = args[14], *tail = args[16];
    if (!PyType_Check(cls) || !PyType_IsSubtype((PyTypeObject *)cls, &PyTuple_Type))
        return PyErr_Format(PyExc_TypeError, "fused_objects: cls must be a tuple type");
    if (!PyTuple_Check(tail) || PyTuple_GET_SIZE(tail) != 4)
        return PyErr_Format(PyExc_TypeError, "fused_objects: radar_only must be a 4-tuple");
    PyTypeObject *type = (PyTypeObject *)cls;
    double sh = PyFloat_AsDouble(args[6]), ch = PyFloat_AsDouble(args[7]);
    double x0 = PyFloat_AsDouble(args[8]), y0 = PyFloat_AsDouble(args[9]);
    if (PyErr_Occurred()) return NULL;
    PyObject *lists[5] = {args[1], args[10], args[11], args[12], args[13]};
    static const char *const list_names[5] = {"kinds", "class_ids", "refs", "radar_ids",
                                              "scores"};
    for (int k = 0; k < 5; k++)
        if (!PyList_Check(lists[k]))
            return PyErr_Format(PyExc_TypeError, "fused_objects: %s must be a list",
                                list_names[k]);
    PyObject *arr_args[5] = {args[2], args[3], args[4], args[5], args[15]};
    static const char kinds[] = "ffffb";
    static const int wr[5] = {0, 0, 0, 0, 0};
    static const char *const names[5] = {"range_m", "azimuth_deg", "cos_a", "sin_a", "matched"};
    Arr a[5];
    if (arrs_get(arr_args, a, kinds, wr, 5, names) < 0) return NULL;
    const double *rng = F64(a[0]), *az = F64(a[1]), *ca = F64(a[2]), *sa = F64(a[3]);
    const uint8_t *matched = U8(a[4]);
    Py_ssize_t n = a[0].n, n_head = PyList_GET_SIZE(lists[0]), n_left = 0;
    PyObject *ret = NULL, *out = NULL;
    for (int k = 1; k < 4; k++)
        if (need_len(&a[k], n, names[k])) goto done;
    for (int k = 1; k < 5; k++) {
        if (PyList_GET_SIZE(lists[k]) != n_head) {
            PyErr_Format(PyExc_ValueError, "fused_objects: %s: %zd items expected, got %zd",
                         list_names[k], n_head, PyList_GET_SIZE(lists[k]));
            goto done;
        }
    }
    if (unmatched_count(seq, &a[4], &n_left) < 0) goto done;
    if (n_head + n_left != n) {
        PyErr_Format(PyExc_ValueError, "fused_objects: %zd rows expected, got %zd",
                     n_head + n_left, n);
        goto done;
    }
    out = PyTuple_New(n);
    if (out == NULL) goto done;
    Py_ssize_t j = 0; /* the radar object of the next radar-only row */
    for (Py_ssize_t i = 0; i < n; i++) {
        double fwd = rng[i] * ca[i], stbd = rng[i] * sa[i];
        double x = (x0 + fwd * sh) + stbd * ch;
        double y = (y0 + fwd * ch) - stbd * sh;
        double values[6] = {fwd, stbd, x, y, rng[i], az[i]};
        PyObject *obj = type->tp_alloc(type, FUSED_FIELDS);
        if (obj == NULL) goto done;
        PyTuple_SET_ITEM(out, i, obj); /* released with `out` from here on */
        for (int k = 0; k < 6; k++) {
            PyObject *f = PyFloat_FromDouble(values[k]);
            if (f == NULL) goto done;
            PyTuple_SET_ITEM(obj, 1 + k, f);
        }
        if (i < n_head) {
            PyTuple_SET_ITEM(obj, 0, Py_NewRef(PyList_GET_ITEM(lists[0], i)));
            for (int k = 1; k < 5; k++)
                PyTuple_SET_ITEM(obj, 6 + k, Py_NewRef(PyList_GET_ITEM(lists[k], i)));
            continue;
        }
        while (matched[j]) j++; /* an unmatched one is left: counted above */
        PyObject *oid = PyObject_GetAttr(PySequence_Fast_GET_ITEM(seq, j), s_object_id);
        j++;
        if (oid == NULL) goto done;
        PyObject *rid = PyNumber_Long(oid);
        Py_DECREF(oid);
        if (rid == NULL) goto done;
        PyTuple_SET_ITEM(obj, 0, Py_NewRef(PyTuple_GET_ITEM(tail, 0)));
        PyTuple_SET_ITEM(obj, 7, Py_NewRef(PyTuple_GET_ITEM(tail, 1)));
        PyTuple_SET_ITEM(obj, 8, Py_NewRef(PyTuple_GET_ITEM(tail, 2)));
        PyTuple_SET_ITEM(obj, 9, rid);
        PyTuple_SET_ITEM(obj, 10, Py_NewRef(PyTuple_GET_ITEM(tail, 3)));
    }
    ret = out;
    out = NULL;
done:
    Py_XDECREF(out);
    arrs_release(a, 5);
    return ret;
}

/* ------------------------------------------------------------------------ tracker step
 * The tracker's scan step (anytimefusion/tracking/tracker.py, `step`) in one call, for the
 * case the vessel runs: every detection a finite position (no bearing-only camera objects)
 * and no dormant-track reacquisition. The caller falls back to the NumPy code otherwise, and
 * when this returns status 1 (a detection it cannot take, or clutter-map keys out of order).
 *
 * Unlike Stage IV's kernels above, this is not bit-identical to its NumPy code: that code's
 * matrix products go through einsum and BLAS, whose order of summation (and use of fused
 * multiply-add) is the library's. The same formulas are evaluated here in a fixed order, so
 * the two agree to rounding (tests/unit/tracking/test_tracker_kernel.py holds them to 1e-9
 * relative, and to equality in every count, flag, id and assignment).
 */

/* parameter vector layout (tracker._kernel_params builds it) */
enum {
    TP_ACCEL_PSD,
    TP_RADAR_RANGE_SIGMA,
    TP_RADAR_SB,
    TP_FUSED_SB,
    TP_CAMERA_SB,
    TP_CAM_RANGE_FRAC,
    TP_CAM_RANGE_MIN,
    TP_GATE_D2,
    TP_CONFIRM_M,
    TP_CONFIRM_N,
    TP_DELETE_AFTER,
    TP_MAX_SIGMA,
    TP_INIT_SPEED_VAR,
    TP_INIT_MIN_SEP,
    TP_INIT_EXCLUSION,
    TP_COASTING_LAST,
    TP_MIN_DISP,
    TP_MIN_SPEED_SIGMAS,
    TP_N_CLASSES,
    TP_CLUTTER_DENSITY,
    TP_PD,
    TP_LOG_MISS, /* np.log1p(-Pd) */
    TP_LOG_2PI,  /* np.log(2 pi) */
    TP_CONFIRM_SCORE,
    TP_FUSED_CLUTTER_FACTOR,
    TP_TENTATIVE_MAX_AGE,
    TP_DORMANT_SCANS,
    TP_CELL,
    TP_MEMORY,
    TP_PRIOR,
    TP_FLOOR,
    TP_START_FUSED,
    TP_START_RADAR,
    TP_START_CAMERA,
    TP_COUNT
};

#define KIND_FUSED 1
#define KIND_RADAR 2
#define KIND_CAMERA 3
#define CELL_KEY_OFFSET ((int64_t)1 << 30)

/* The inverse of the 2 x 2 matrix [[a, b], [c, e]] into inv (row-major), as
   kalman.inv_det_2x2 writes it; returns the determinant. */
static inline double inv2(double a, double b, double c, double e, double inv[4]) {
    double det = a * e - b * c;
    inv[0] = e / det;
    inv[1] = -b / det;
    inv[2] = -c / det;
    inv[3] = a / det;
    return det;
}

/* v^T M v for a 2 x 2 M (row-major) */
static inline double quad2(const double m[4], double v0, double v1) {
    return v0 * (m[0] * v0 + m[1] * v1) + v1 * (m[2] * v0 + m[3] * v1);
}

static inline int64_t cell_key(int64_t ix, int64_t iy) {
    uint64_t hi = (uint64_t)wadd(ix, CELL_KEY_OFFSET) << 31;
    return (int64_t)(hi | (uint64_t)wadd(iy, CELL_KEY_OFFSET));
}

/* Minimum-cost assignment of the rows of an nr x nc cost matrix (row-major, every entry
 * finite, nr <= nc) to distinct columns: successive shortest augmenting paths with row and
 * column potentials (the method SciPy's linear_sum_assignment uses). col4row gets each row's
 * column. Scratch: fw nr + 2 nc doubles (u, v, dist); iw 3 nc int64 (path, row4col, the
 * columns left) followed by nr + nc bytes (rows and columns seen). Returns 0, or -1 when no
 * path is found (a non-finite entry). */
static int lsap(const double *c, Py_ssize_t nr, Py_ssize_t nc, int64_t *col4row, double *fw,
                int64_t *iw) {
    double *u = fw, *v = fw + nr, *dist = fw + nr + nc;
    int64_t *path = iw, *row4col = iw + nc, *remaining = iw + 2 * nc;
    uint8_t *seen_row = (uint8_t *)(iw + 3 * nc), *seen_col = seen_row + nr;
    for (Py_ssize_t i = 0; i < nr; i++) {
        u[i] = 0.0;
        col4row[i] = -1;
    }
    for (Py_ssize_t j = 0; j < nc; j++) {
        v[j] = 0.0;
        row4col[j] = -1;
    }
    for (Py_ssize_t cur = 0; cur < nr; cur++) {
        Py_ssize_t n_rem = nc;
        for (Py_ssize_t j = 0; j < nc; j++) {
            remaining[j] = nc - 1 - j;
            dist[j] = INFINITY;
            seen_col[j] = 0;
        }
        for (Py_ssize_t i = 0; i < nr; i++) seen_row[i] = 0;
        double min_val = 0.0;
        int64_t i = cur, sink = -1;
        while (sink < 0) {
            seen_row[i] = 1;
            Py_ssize_t best = -1;
            double lowest = INFINITY;
            for (Py_ssize_t q = 0; q < n_rem; q++) {
                int64_t j = remaining[q];
                double r = min_val + c[i * nc + j] - u[i] - v[j];
                if (r < dist[j]) {
                    path[j] = i;
                    dist[j] = r;
                }
                if (dist[j] < lowest || (dist[j] == lowest && row4col[j] < 0)) {
                    lowest = dist[j];
                    best = q;
                }
            }
            if (best < 0 || !isfinite(lowest)) return -1;
            min_val = lowest;
            int64_t j = remaining[best];
            if (row4col[j] < 0)
                sink = j;
            else
                i = row4col[j];
            seen_col[j] = 1;
            remaining[best] = remaining[--n_rem];
        }
        u[cur] += min_val;
        for (Py_ssize_t r = 0; r < nr; r++)
            if (seen_row[r] && r != cur) u[r] += min_val - dist[col4row[r]];
        for (Py_ssize_t j = 0; j < nc; j++)
            if (seen_col[j]) v[j] -= min_val - dist[j];
        for (int64_t j = sink;;) {
            int64_t r = path[j];
            row4col[j] = r;
            int64_t prev = col4row[r];
            col4row[r] = j;
            j = prev;
            if (r == cur) break;
        }
    }
    return 0;
}

/* Scratch for the assignments of one step (sized for T tracks and D detections). */
typedef struct {
    double *sub, *fw;
    int64_t *iw, *col4row;
} GnnWork;

/* tracker.gnn_assign: the Hungarian assignment on cost[rows][:, cols] (T x D row-major,
 * inf = outside the gate), entries that are not finite replaced by a cost no set of gated
 * pairs can beat; the gated pairs it chose appended to out_r/out_c (*n_out counts them). */
static int gnn(const double *cost, Py_ssize_t nd, const int64_t *rows, Py_ssize_t nr,
               const int64_t *cols, Py_ssize_t nc, GnnWork *w, int64_t *out_r, int64_t *out_c,
               Py_ssize_t *n_out) {
    if (nr == 0 || nc == 0) return 0;
    int transpose = nr > nc;
    Py_ssize_t a = transpose ? nc : nr, b = transpose ? nr : nc; /* a <= b */
    double top = -1.0;
    int any = 0;
    for (Py_ssize_t i = 0; i < nr; i++)
        for (Py_ssize_t j = 0; j < nc; j++) {
            double x = cost[rows[i] * nd + cols[j]];
            if (isfinite(x)) {
                any = 1;
                top = np_max(top, fabs(x));
            }
        }
    if (!any) return 0;
    double big = (top + 1.0) * ((double)nr + (double)nc + 1.0);
    for (Py_ssize_t i = 0; i < nr; i++)
        for (Py_ssize_t j = 0; j < nc; j++) {
            double x = cost[rows[i] * nd + cols[j]];
            w->sub[transpose ? j * nr + i : i * nc + j] = isfinite(x) ? x : big;
        }
    if (lsap(w->sub, a, b, w->col4row, w->fw, w->iw) < 0) return -1;
    for (Py_ssize_t k = 0; k < a; k++) {
        Py_ssize_t i = transpose ? w->col4row[k] : k, j = transpose ? k : w->col4row[k];
        if (isfinite(cost[rows[i] * nd + cols[j]])) {
            out_r[*n_out] = rows[i];
            out_c[*n_out] = cols[j];
            (*n_out)++;
        }
    }
    return 0;
}

/* tracker.clutter_density at one position (the Gamma-posterior mean over its 3 x 3 cells) */
static double clutter_at(const double *prm, const int64_t *keys, const double *counts,
                         Py_ssize_t nk, double exposure, double x, double y) {
    double lam0 = prm[TP_CLUTTER_DENSITY], cell = prm[TP_CELL];
    if (cell <= 0.0) return lam0;
    int64_t ix = cast_i64(floor(x / cell)), iy = cast_i64(floor(y / cell));
    double sum = 0.0;
    for (int di = -1; di <= 1; di++)
        for (int dj = -1; dj <= 1; dj++) {
            if (nk == 0) continue;
            int64_t k = cell_key(wadd(ix, di), wadd(iy, dj));
            Py_ssize_t lo = 0, hi = nk; /* np.searchsorted, side left */
            while (lo < hi) {
                Py_ssize_t mid = lo + (hi - lo) / 2;
                if (keys[mid] < k)
                    lo = mid + 1;
                else
                    hi = mid;
            }
            if (lo > nk - 1) lo = nk - 1;
            sum += keys[lo] == k ? counts[lo] : 0.0;
        }
    double area = 9.0 * cell * cell, prior = prm[TP_PRIOR];
    double lam = (lam0 * area * prior + sum) / (area * (prior + exposure));
    return np_max(lam, lam0 * prm[TP_FLOOR]);
}

static int cmp_i64(const void *a, const void *b) {
    int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
    return (x > y) - (x < y);
}

/* track_step(prm, nav_xy, dt_s, det_xy, det_kind, det_class,
 *            ids, states, covs, hits, misses, age, history, confirmed, dormant, max_disp,
 *            score, origin, votes, ckeys, ccounts, exposure, next_id,
 *            o_ids, o_states, o_covs, o_hits, o_misses, o_age, o_history, o_confirmed,
 *            o_sensors, o_votes, o_origin, o_max_disp, o_score, o_dormant, o_ckeys, o_ccounts)
 *   -> (status, n_tracks, n_keys, next_id, exposure)
 *
 * Inputs: T tracks (arrays of T, 4 T, 16 T, 2 T, C T items; confirmed/dormant bool), D
 * detections (det_xy 2 D; det_kind 1 fused, 2 radar only, 3 camera only), K clutter cells.
 * Outputs: room for T + D tracks and K + D cells; the first n_tracks / n_keys are the new
 * state (the kept tracks in their order, then the new ones). status 1: nothing written, run
 * the NumPy code (a detection that is not a finite position, or keys out of order).
 */
static PyObject *k_track_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    enum { N_IN = 20, N_OUT = 16 };
    if (nargs != N_IN + 3 + N_OUT)
        return PyErr_Format(PyExc_TypeError, "track_step takes 39 arguments");
    double dt = PyFloat_AsDouble(args[N_IN]);
    double exposure = PyFloat_AsDouble(args[N_IN + 1]);
    int64_t next_id = PyLong_AsLongLong(args[N_IN + 2]);
    if (PyErr_Occurred()) return NULL;
    static const char in_kinds[] = "fffiiiffiiiibbffffif";
    static const int no_write[N_IN] = {0};
    static const char *const in_names[N_IN] = {
        "prm",     "nav_xy",  "det_xy",    "det_kind", "det_class", "ids",   "states",
        "covs",    "hits",    "misses",    "age",      "history",   "confirmed", "dormant",
        "max_disp", "score",  "origin",    "votes",    "ckeys",     "ccounts"};
    static const char out_kinds[] = "iffiiiibiffffbif";
    static const int all_write[N_OUT] = {1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1};
    static const char *const out_names[N_OUT] = {
        "o_ids",     "o_states",    "o_covs",    "o_hits",  "o_misses",   "o_age",
        "o_history", "o_confirmed", "o_sensors", "o_votes", "o_origin",   "o_max_disp",
        "o_score",   "o_dormant",   "o_ckeys",   "o_ccounts"};
    Arr in[N_IN], out[N_OUT];
    if (arrs_get(args, in, in_kinds, no_write, N_IN, in_names) < 0) return NULL;
    if (arrs_get(args + N_IN + 3, out, out_kinds, all_write, N_OUT, out_names) < 0) {
        arrs_release(in, N_IN);
        return NULL;
    }
    PyObject *ret = NULL;
    char *block = NULL;
    const double *prm = F64(in[0]), *nav = F64(in[1]), *zxy = F64(in[2]);
    const int64_t *kind_in = I64(in[3]), *cls = I64(in[4]), *ids = I64(in[5]);
    const double *st = F64(in[6]), *cv = F64(in[7]);
    const int64_t *hits = I64(in[8]), *misses = I64(in[9]), *age = I64(in[10]),
                  *history = I64(in[11]);
    const uint8_t *confirmed = U8(in[12]), *dormant = U8(in[13]);
    const double *max_disp = F64(in[14]), *score_in = F64(in[15]), *origin = F64(in[16]),
                 *votes_in = F64(in[17]);
    const int64_t *ckeys = I64(in[18]);
    const double *ccounts = F64(in[19]);
    Py_ssize_t D = in[3].n, T = in[5].n, K = in[18].n;
    if (need_len(&in[0], TP_COUNT, "prm") || need_len(&in[1], 2, "nav_xy")) goto done;
    int64_t C = cast_i64(prm[TP_N_CLASSES]);
    int64_t confirm_m = cast_i64(prm[TP_CONFIRM_M]), confirm_n = cast_i64(prm[TP_CONFIRM_N]);
    if (!(C >= 1 && C <= 1024) || !(confirm_m >= 1 && confirm_m <= confirm_n && confirm_n <= 62)) {
        PyErr_SetString(PyExc_ValueError, "track_step: bad n_classes or confirm_m/confirm_n");
        goto done;
    }
    if (T > ((Py_ssize_t)1 << 20) || D > ((Py_ssize_t)1 << 20) || K > ((Py_ssize_t)1 << 40)) {
        PyErr_SetString(PyExc_ValueError, "track_step: too many tracks, detections or cells");
        goto done;
    }
    Py_ssize_t cap = T + D, kcap = K + D;
    if (need_len(&in[2], 2 * D, "det_xy") || need_len(&in[4], D, "det_class") ||
        need_len(&in[6], 4 * T, "states") || need_len(&in[7], 16 * T, "covs") ||
        need_len(&in[8], T, "hits") || need_len(&in[9], T, "misses") ||
        need_len(&in[10], T, "age") || need_len(&in[11], T, "history") ||
        need_len(&in[12], T, "confirmed") || need_len(&in[13], T, "dormant") ||
        need_len(&in[14], T, "max_disp") || need_len(&in[15], T, "score") ||
        need_len(&in[16], 2 * T, "origin") || need_len(&in[17], C * T, "votes") ||
        need_len(&in[19], K, "ccounts"))
        goto done;
    {
        static const Py_ssize_t per[N_OUT] = {1, 4, 16, 1, 1, 1, 1, 1, 1, 0, 2, 1, 1, 1, 1, 1};
        for (int k = 0; k < N_OUT; k++) {
            Py_ssize_t want = (k == 9 ? (Py_ssize_t)C : per[k]) * (k >= 14 ? kcap : cap);
            if (need_len(&out[k], want, out_names[k])) goto done;
        }
    }
    /* every detection a finite position of a known kind, keys strictly increasing: else the
       NumPy code (which raises for the bad ones and takes bearing-only cameras) */
    int fallback = 0;
    for (Py_ssize_t d = 0; d < D; d++)
        if (kind_in[d] < KIND_FUSED || kind_in[d] > KIND_CAMERA || !isfinite(zxy[2 * d]) ||
            !isfinite(zxy[2 * d + 1]))
            fallback = 1;
    for (Py_ssize_t k = 1; k < K; k++)
        if (ckeys[k] <= ckeys[k - 1]) fallback = 1;
    if (fallback) {
        ret = Py_BuildValue("(innLd)", 1, (Py_ssize_t)0, (Py_ssize_t)0, (long long)next_id,
                            exposure);
        goto done;
    }

    /* scratch, one block: doubles, then int64, then bytes */
    Py_ssize_t TD = T * D, nmax = (T > D ? T : D) + 1;
    Py_ssize_t n_f = 4 * T + 16 * T + 4 * D + 4 * TD + T + 3 * nmax;
    Py_ssize_t n_i = 4 * nmax + 3 * nmax + T + 3 * D + 4;
    Py_ssize_t n_b = 5 * D + T + 2 * nmax + 8;
    block = PyMem_Malloc((size_t)(8 * (n_f + n_i) + n_b));
    if (block == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    double *x = (double *)block, *p = x + 4 * T, *R = p + 16 * T, *d2 = R + 4 * D,
           *logdet = d2 + TD, *cost = logdet + TD, *score = cost + TD;
    GnnWork w;
    w.sub = score + T; /* TD */
    w.fw = w.sub + TD; /* u, v, dist: 3 nmax */
    int64_t *ib = (int64_t *)(block + 8 * n_f);
    w.iw = ib;                      /* path, row4col, remaining: 3 nmax, seen flags */
    w.col4row = ib + 4 * nmax;      /* nmax */
    int64_t *ar = w.col4row + nmax; /* assigned pairs: at most min(T, D) */
    int64_t *ac = ar + nmax;
    int64_t *rowsel = ac + nmax, *colsel = rowsel + T + 1, *chosen = colsel + D + 1,
            *new_keys = chosen + D + 1;
    uint8_t *bb = (uint8_t *)(block + 8 * (n_f + n_i));
    uint8_t *kind = bb, *col_used = kind + D, *excluded = col_used + D, *near = excluded + D,
            *on_target = near + D, *hit = on_target + D;
    /* the kinds, copied once checked: an output array that is also det_kind cannot change
       them under the tables they index */
    for (Py_ssize_t d = 0; d < D; d++) kind[d] = (uint8_t)kind_in[d];

    /* -- predict (constant velocity, white-noise acceleration) */
    double q = prm[TP_ACCEL_PSD];
    for (Py_ssize_t t = 0; t < T; t++) {
        const double *s = st + 4 * t, *P = cv + 16 * t;
        double *xs = x + 4 * t, *Pn = p + 16 * t;
        if (!(dt > 0.0)) {
            memcpy(xs, s, 4 * sizeof(double));
            memcpy(Pn, P, 16 * sizeof(double));
            continue;
        }
        xs[0] = s[0] + dt * s[2];
        xs[1] = s[1] + dt * s[3];
        xs[2] = s[2];
        xs[3] = s[3];
        double A[16]; /* F P */
        for (int j = 0; j < 4; j++) {
            A[0 * 4 + j] = P[0 * 4 + j] + dt * P[2 * 4 + j];
            A[1 * 4 + j] = P[1 * 4 + j] + dt * P[3 * 4 + j];
            A[2 * 4 + j] = P[2 * 4 + j];
            A[3 * 4 + j] = P[3 * 4 + j];
        }
        for (int i = 0; i < 4; i++) { /* (F P) F^T */
            Pn[i * 4 + 0] = A[i * 4 + 0] + dt * A[i * 4 + 2];
            Pn[i * 4 + 1] = A[i * 4 + 1] + dt * A[i * 4 + 3];
            Pn[i * 4 + 2] = A[i * 4 + 2];
            Pn[i * 4 + 3] = A[i * 4 + 3];
        }
        double d3 = dt * dt * dt / 3.0, dd2 = dt * dt / 2.0;
        Pn[0] += q * d3;
        Pn[5] += q * d3;
        Pn[2] += q * dd2;
        Pn[8] += q * dd2;
        Pn[7] += q * dd2;
        Pn[13] += q * dd2;
        Pn[10] += q * dt;
        Pn[15] += q * dt;
    }

    /* -- measurements: the converted covariance of each polar measurement */
    for (Py_ssize_t d = 0; d < D; d++) {
        double dx = zxy[2 * d] - nav[0], dy = zxy[2 * d + 1] - nav[1];
        double rng = hypot(dx, dy), b = atan2(dx, dy);
        int camera = kind[d] == KIND_CAMERA;
        double sr = camera ? np_max(prm[TP_CAM_RANGE_FRAC] * rng, prm[TP_CAM_RANGE_MIN])
                           : prm[TP_RADAR_RANGE_SIGMA];
        double sb = kind[d] == KIND_FUSED ? prm[TP_FUSED_SB]
                    : camera             ? prm[TP_CAMERA_SB]
                                         : prm[TP_RADAR_SB];
        double sn = sin(b), cs = cos(b), var_r = sr * sr, vt = rng * sb, var_t = vt * vt;
        double u[2] = {sn, cs}, tv[2] = {cs, -sn};
        for (int i = 0; i < 2; i++)
            for (int j = 0; j < 2; j++)
                R[4 * d + 2 * i + j] = var_r * u[i] * u[j] + var_t * tv[i] * tv[j];
    }

    /* -- exclusion around confirmed tracks, gating */
    double gate = prm[TP_GATE_D2], excl = prm[TP_INIT_EXCLUSION];
    for (Py_ssize_t d = 0; d < D; d++) excluded[d] = near[d] = col_used[d] = 0;
    for (Py_ssize_t t = 0; t < T; t++) {
        const double *xs = x + 4 * t, *P = p + 16 * t;
        int live = confirmed[t] && !dormant[t];
        for (Py_ssize_t d = 0; d < D; d++) {
            double n0 = zxy[2 * d] - xs[0], n1 = zxy[2 * d + 1] - xs[1];
            if (excl > 0.0 && live && hypot(n0, n1) <= excl) excluded[d] = 1;
            const double *Rd = R + 4 * d;
            double si[4];
            double det = inv2(P[0] + Rd[0], P[1] + Rd[1], P[4] + Rd[2], P[5] + Rd[3], si);
            double m = quad2(si, n0, n1), ld = log(det);
            d2[t * D + d] = m;
            logdet[t * D + d] = ld;
            cost[t * D + d] = m <= gate ? m + ld : INFINITY;
            if (m <= gate) near[d] = 1;
        }
    }

    /* -- association: confirmed tracks first (with coasting_last those that held on to a plot
       before those coasting), then tentative ones, each time on the plots left */
    Py_ssize_t na = 0, nrs, ncs;
    for (int phase = 0; phase < 3; phase++) {
        int coasting_last = prm[TP_COASTING_LAST] != 0.0;
        if (phase == 1 && !coasting_last) continue;
        nrs = ncs = 0;
        for (Py_ssize_t t = 0; t < T; t++) {
            int take = phase == 2   ? !confirmed[t]
                       : !coasting_last ? confirmed[t]
                       : phase == 0 ? (confirmed[t] && misses[t] == 0)
                                    : (confirmed[t] && misses[t] != 0);
            if (take) rowsel[nrs++] = t;
        }
        for (Py_ssize_t d = 0; d < D; d++)
            if (!col_used[d]) colsel[ncs++] = d;
        Py_ssize_t first = na;
        if (gnn(cost, D, rowsel, nrs, colsel, ncs, &w, ar, ac, &na) < 0) {
            PyErr_SetString(PyExc_ValueError, "track_step: the assignment found no matching");
            goto done;
        }
        for (Py_ssize_t k = first; k < na; k++) col_used[ac[k]] = 1;
    }

    /* -- track score, Kalman update (Joseph form), sensors, votes */
    double *o_states = F64(out[1]), *o_covs = F64(out[2]), *o_votes = F64(out[9]);
    int64_t *o_sensors = I64(out[8]);
    int clutter_on = prm[TP_CLUTTER_DENSITY] > 0.0;
    /* the first T rows of o_sensors and o_votes hold every track's until the kept ones are
       moved down (below) */
    for (Py_ssize_t t = 0; t < T; t++) {
        score[t] = score_in[t];
        hit[t] = 0;
        o_sensors[t] = 0;
    }
    memcpy(o_votes, votes_in, (size_t)(C * T) * sizeof(double));
    for (Py_ssize_t k = 0; k < na; k++) {
        int64_t t = ar[k], d = ac[k];
        if (clutter_on) {
            double lam = clutter_at(prm, ckeys, ccounts, K, exposure, zxy[2 * d], zxy[2 * d + 1]);
            lam = lam * (kind[d] == KIND_FUSED ? prm[TP_FUSED_CLUTTER_FACTOR] : 1.0);
            score[t] += log(prm[TP_PD] / lam) - 0.5 * d2[t * D + d] - prm[TP_LOG_2PI] -
                        0.5 * logdet[t * D + d];
        }
        double *xs = x + 4 * t, *P = p + 16 * t;
        const double *Rd = R + 4 * d;
        double si[4]; /* S^-1, S = P[:2, :2] + R */
        inv2(P[0] + Rd[0], P[1] + Rd[1], P[4] + Rd[2], P[5] + Rd[3], si);
        double G[8]; /* gain (4 x 2) = P[:, :2] S^-1 */
        for (int i = 0; i < 4; i++)
            for (int j = 0; j < 2; j++)
                G[2 * i + j] = P[4 * i + 0] * si[j] + P[4 * i + 1] * si[2 + j];
        double n0 = zxy[2 * d] - xs[0], n1 = zxy[2 * d + 1] - xs[1];
        for (int i = 0; i < 4; i++) xs[i] = xs[i] + (G[2 * i] * n0 + G[2 * i + 1] * n1);
        double IK[16], M[16], Pn[16];
        for (int i = 0; i < 4; i++)
            for (int j = 0; j < 4; j++)
                IK[4 * i + j] = (i == j ? 1.0 : 0.0) - (j < 2 ? G[2 * i + j] : 0.0);
        for (int i = 0; i < 4; i++) /* (I - KH) P */
            for (int j = 0; j < 4; j++) {
                double s = 0.0;
                for (int l = 0; l < 4; l++) s += IK[4 * i + l] * P[4 * l + j];
                M[4 * i + j] = s;
            }
        for (int i = 0; i < 4; i++) /* ... (I - KH)^T + K R K^T */
            for (int j = 0; j < 4; j++) {
                double s = 0.0, kr = 0.0;
                for (int l = 0; l < 4; l++) s += M[4 * i + l] * IK[4 * j + l];
                for (int l = 0; l < 2; l++)
                    for (int m = 0; m < 2; m++) kr += G[2 * i + l] * Rd[2 * l + m] * G[2 * j + m];
                Pn[4 * i + j] = s + kr;
            }
        for (int i = 0; i < 4; i++)
            for (int j = 0; j < 4; j++) P[4 * i + j] = 0.5 * (Pn[4 * i + j] + Pn[4 * j + i]);
        o_sensors[t] = kind[d];
        hit[t] = 1;
        if (kind[d] != KIND_RADAR && cls[d] >= 0 && cls[d] < C) o_votes[t * C + cls[d]] += 1.0;
    }

    /* -- maintenance; the kept tracks moved into place (a kept row only ever moves down) */
    int64_t *o_ids = I64(out[0]), *o_hits = I64(out[3]), *o_misses = I64(out[4]),
            *o_age = I64(out[5]), *o_history = I64(out[6]);
    uint8_t *o_confirmed = U8(out[7]), *o_dormant = U8(out[13]);
    double *o_origin = F64(out[10]), *o_max_disp = F64(out[11]), *o_score = F64(out[12]);
    int64_t window = (int64_t)(((uint64_t)1 << confirm_n) - 1);
    int64_t max_tent_age = clutter_on ? cast_i64(prm[TP_TENTATIVE_MAX_AGE]) : confirm_n;
    int64_t delete_after = cast_i64(prm[TP_DELETE_AFTER]);
    int64_t drop_after = wadd(delete_after, cast_i64(prm[TP_DORMANT_SCANS]));
    double min_disp = prm[TP_MIN_DISP], moved_m = np_max(prm[TP_MIN_DISP], prm[TP_CELL]);
    double k_speed = prm[TP_MIN_SPEED_SIGMAS];
    Py_ssize_t n_out = 0;
    for (Py_ssize_t t = 0; t < T; t++) {
        if (clutter_on && !hit[t]) score[t] += prm[TP_LOG_MISS];
        int64_t hist = (int64_t)(((uint64_t)history[t] << 1) | hit[t]) & window;
        int64_t ag = wadd(age[t], 1), mi = hit[t] ? 0 : wadd(misses[t], 1);
        int passes = __builtin_popcountll((unsigned long long)hist) >= confirm_m;
        if (clutter_on) passes = passes && score[t] >= prm[TP_CONFIRM_SCORE];
        int conf = confirmed[t] || passes;
        int dorm = (dormant[t] || (conf && mi >= delete_after)) && !((hist & 3) == 3);
        const double *xs = x + 4 * t, *P = p + 16 * t;
        double disp = hypot(xs[0] - origin[2 * t], xs[1] - origin[2 * t + 1]);
        double md = hit[t] ? np_max(max_disp[t], disp) : max_disp[t];
        if (k_speed > 0.0 && hit[t]) { /* kalman.velocity_significance */
            double vi[4];
            inv2(P[10], P[11], P[14], P[15], vi);
            if (quad2(vi, xs[2], xs[3]) >= k_speed * k_speed) md = np_max(md, min_disp);
        }
        double pa = P[0], pb = P[1], pd = P[5], hd = pa - pd;
        double sigma = sqrt(0.5 * (pa + pd) + sqrt(0.25 * (hd * hd) + pb * pb));
        int hopeless = !conf && (ag >= max_tent_age || mi > confirm_n - confirm_m);
        int keep = !hopeless && !(conf && mi >= drop_after) && sigma <= prm[TP_MAX_SIGMA];
        if (!keep) continue;
        Py_ssize_t o = n_out++;
        o_ids[o] = ids[t];
        memcpy(o_states + 4 * o, xs, 4 * sizeof(double));
        memcpy(o_covs + 16 * o, P, 16 * sizeof(double));
        o_hits[o] = wadd(hits[t], hit[t]);
        o_misses[o] = mi;
        o_age[o] = ag;
        o_history[o] = hist;
        o_confirmed[o] = (uint8_t)conf;
        o_sensors[o] = o_sensors[t];
        memmove(o_votes + C * o, o_votes + C * t, (size_t)C * sizeof(double));
        o_origin[2 * o] = origin[2 * t];
        o_origin[2 * o + 1] = origin[2 * t + 1];
        o_max_disp[o] = md;
        o_score[o] = score[t];
        o_dormant[o] = (uint8_t)dorm;
    }

    /* -- clutter map: forgotten by one scan; this scan's radar plots added, except those that
       updated a confirmed track that has moved */
    int64_t *o_ckeys = I64(out[14]);
    double *o_ccounts = F64(out[15]);
    Py_ssize_t n_keys = 0;
    double exposure_out = exposure;
    if (prm[TP_CELL] > 0.0) {
        double keepf = 1.0 - 1.0 / np_max(prm[TP_MEMORY], 1.0);
        for (Py_ssize_t d = 0; d < D; d++) on_target[d] = 0;
        for (Py_ssize_t k = 0; k < na; k++)
            on_target[ac[k]] = confirmed[ar[k]] && max_disp[ar[k]] >= moved_m;
        Py_ssize_t n_new = 0;
        for (Py_ssize_t d = 0; d < D; d++)
            if (kind[d] != KIND_CAMERA && !on_target[d])
                new_keys[n_new++] = cell_key(cast_i64(floor(zxy[2 * d] / prm[TP_CELL])),
                                             cast_i64(floor(zxy[2 * d + 1] / prm[TP_CELL])));
        qsort(new_keys, (size_t)n_new, sizeof(int64_t), cmp_i64);
        Py_ssize_t i = 0, j = 0;
        while (i < K || j < n_new) {
            int64_t key = (j >= n_new || (i < K && ckeys[i] <= new_keys[j])) ? ckeys[i]
                                                                               : new_keys[j];
            double total = 0.0;
            if (i < K && ckeys[i] == key) total += ccounts[i++] * keepf;
            for (; j < n_new && new_keys[j] == key; j++) total += 1.0;
            if (total >= 0.01) {
                o_ckeys[n_keys] = key;
                o_ccounts[n_keys++] = total;
            }
        }
        exposure_out = exposure * keepf + 1.0;
    } else {
        for (Py_ssize_t k = 0; k < K; k++) {
            o_ckeys[k] = ckeys[k];
            o_ccounts[k] = ccounts[k];
        }
        n_keys = K;
    }

    /* -- initiation: a tentative track per unassigned detection that no track gates, of a kind
       that may start one, at least init_min_separation_m from those chosen before it */
    double start_by_kind[4] = {0.0, prm[TP_START_FUSED], prm[TP_START_RADAR],
                               prm[TP_START_CAMERA]};
    Py_ssize_t n_new = 0;
    for (Py_ssize_t d = 0; d < D; d++) {
        int candidate = !col_used[d] && !near[d] && start_by_kind[kind[d]] != 0.0 &&
                        !(excl > 0.0 && excluded[d]);
        if (!candidate) continue;
        int ok = 1;
        for (Py_ssize_t k = 0; k < n_new && ok; k++) {
            int64_t o = chosen[k];
            ok = hypot(zxy[2 * d] - zxy[2 * o], zxy[2 * d + 1] - zxy[2 * o + 1]) >=
                 prm[TP_INIT_MIN_SEP];
        }
        if (ok) chosen[n_new++] = d;
    }
    for (Py_ssize_t k = 0; k < n_new; k++) {
        int64_t d = chosen[k];
        Py_ssize_t o = n_out++;
        o_ids[o] = wadd(next_id, k);
        double *xs = o_states + 4 * o, *P = o_covs + 16 * o;
        xs[0] = zxy[2 * d];
        xs[1] = zxy[2 * d + 1];
        xs[2] = xs[3] = 0.0;
        for (int m = 0; m < 16; m++) P[m] = 0.0;
        P[0] = R[4 * d];
        P[1] = R[4 * d + 1];
        P[4] = R[4 * d + 2];
        P[5] = R[4 * d + 3];
        P[10] = P[15] = prm[TP_INIT_SPEED_VAR];
        o_hits[o] = 1;
        o_misses[o] = 0;
        o_age[o] = 1;
        o_history[o] = 1;
        o_confirmed[o] = confirm_m <= 1;
        o_sensors[o] = kind[d];
        for (int64_t m = 0; m < C; m++) o_votes[C * o + m] = 0.0;
        if (kind[d] != KIND_RADAR && cls[d] >= 0 && cls[d] < C) o_votes[C * o + cls[d]] += 1.0;
        o_origin[2 * o] = zxy[2 * d];
        o_origin[2 * o + 1] = zxy[2 * d + 1];
        o_max_disp[o] = 0.0;
        o_score[o] = 0.0;
        o_dormant[o] = 0;
    }
    ret = Py_BuildValue("(innLd)", 0, n_out, n_keys, (long long)wadd(next_id, n_new),
                        exposure_out);
done:
    PyMem_Free(block);
    arrs_release(in, N_IN);
    arrs_release(out, N_OUT);
    return ret;
}

/* lsap(cost, n_rows, n_cols, col4row): the assignment above on its own (tests compare it with
 * SciPy's): cost row-major, finite, n_rows <= n_cols; col4row (n_rows int64) gets each row's
 * column. */
static PyObject *k_lsap(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 4) return PyErr_Format(PyExc_TypeError, "lsap takes 4 arguments");
    Py_ssize_t nr = PyLong_AsSsize_t(args[1]), nc = PyLong_AsSsize_t(args[2]);
    if (PyErr_Occurred()) return NULL;
    if (nr < 0 || nc < nr || nc > (Py_ssize_t)1 << 24)
        return PyErr_Format(PyExc_ValueError, "lsap: need 0 <= n_rows <= n_cols");
    static const char kinds[] = "fi";
    static const int wr[2] = {0, 1};
    static const char *const names[2] = {"cost", "col4row"};
    PyObject *arr_args[2] = {args[0], args[3]};
    Arr a[2];
    if (arrs_get(arr_args, a, kinds, wr, 2, names) < 0) return NULL;
    PyObject *ret = NULL;
    void *fw = NULL, *iw = NULL;
    if (need_len(&a[0], nr * nc, "cost") || need_len(&a[1], nr, "col4row")) goto done;
    for (Py_ssize_t k = 0; k < a[0].n; k++)
        if (!isfinite(F64(a[0])[k])) {
            PyErr_SetString(PyExc_ValueError, "lsap: every cost must be finite");
            goto done;
        }
    fw = PyMem_Malloc((size_t)(nr + 2 * nc + 1) * sizeof(double));
    iw = PyMem_Malloc((size_t)(4 * nc + nr + 1) * sizeof(int64_t));
    if (fw == NULL || iw == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    if (lsap(F64(a[0]), nr, nc, I64(a[1]), fw, iw) < 0) {
        PyErr_SetString(PyExc_ValueError, "lsap: no complete matching");
        goto done;
    }
    ret = Py_NewRef(Py_None);
done:
    PyMem_Free(fw);
    PyMem_Free(iw);
    arrs_release(a, 2);
    return ret;
}

static PyMethodDef methods[] = {
    {"march", (PyCFunction)(void (*)(void))k_march, METH_FASTCALL, "Ray marching (rays.py)."},
    {"contour_extents", (PyCFunction)(void (*)(void))k_contour_extents, METH_FASTCALL,
     "Contour extents after the arctangent (polar.py)."},
    {"rasterise", (PyCFunction)(void (*)(void))k_rasterise, METH_FASTCALL,
     "Contour edges onto the polar grid (polar.py)."},
    {"raster_layout", (PyCFunction)(void (*)(void))k_raster_layout, METH_FASTCALL,
     "Bin layout of the contours to rasterise (polar.py)."},
    {"strip_extent", (PyCFunction)(void (*)(void))k_strip_extent, METH_FASTCALL,
     "Bins and range extent of regular strips (polar.py)."},
    {"unwrap_rows", (PyCFunction)(void (*)(void))k_unwrap_rows, METH_FASTCALL,
     "Seam-free azimuths of single-object strips (core.py)."},
    {"strip_fill", (PyCFunction)(void (*)(void))k_strip_fill, METH_FASTCALL,
     "Range intervals of regular strips (polar.py)."},
    {"extent_pairs", (PyCFunction)(void (*)(void))k_extent_pairs, METH_FASTCALL,
     "Pairs with overlapping extents (polar.py)."},
    {"intersection_areas", (PyCFunction)(void (*)(void))k_intersection_areas, METH_FASTCALL,
     "Intersection areas of shape pairs (polar.py)."},
    {"window_cells", (PyCFunction)(void (*)(void))k_window_cells, METH_FASTCALL,
     "Window and start cells of rays (rays.py)."},
    {"areas", (PyCFunction)(void (*)(void))k_areas, METH_FASTCALL, "Shape areas (polar.py)."},
    {"occluder_far", (PyCFunction)(void (*)(void))k_occluder_far, METH_FASTCALL,
     "Far end of each object's occluder (core.py)."},
    {"clutter_disc_columns", (PyCFunction)(void (*)(void))k_clutter_disc_columns, METH_FASTCALL,
     "Columns of the sea-clutter disc (radar_accumulation.py)."},
    {"polyval", (PyCFunction)(void (*)(void))k_polyval, METH_FASTCALL,
     "Azimuth polynomial of pixel columns (frames.AzimuthModel)."},
    {"pair_scores", (PyCFunction)(void (*)(void))k_pair_scores, METH_FASTCALL,
     "Overlap score and IoU of pairs (core.py)."},
    {"live_columns", (PyCFunction)(void (*)(void))k_live_columns, METH_FASTCALL,
     "Radar objects some pair scores enough with (core.py)."},
    {"scatter_live", (PyCFunction)(void (*)(void))k_scatter_live, METH_FASTCALL,
     "Pair scores into the live score matrices (core.py)."},
    {"box_pixels", (PyCFunction)(void (*)(void))k_box_pixels, METH_FASTCALL,
     "Pixel columns and contact rows of boxes (rays.py)."},
    {"grid_cells", (PyCFunction)(void (*)(void))k_grid_cells, METH_FASTCALL,
     "Bilinear cells of pixels in their lens grids (rays.py)."},
    {"blend", (PyCFunction)(void (*)(void))k_blend, METH_FASTCALL,
     "Bilinear blend of grid-node rays (rays.py)."},
    {"gather_nodes", (PyCFunction)(void (*)(void))k_gather_nodes, METH_FASTCALL,
     "Grid-node rays from a lens's node cache (rays.py)."},
    {"sea_ranges", (PyCFunction)(void (*)(void))k_sea_ranges, METH_FASTCALL,
     "Sea-plane ranges of rays at three pitches (rays.py)."},
    {"error_windows", (PyCFunction)(void (*)(void))k_error_windows, METH_FASTCALL,
     "Search starts and windows of the error columns (core.py)."},
    {"occlusion_windows", (PyCFunction)(void (*)(void))k_occlusion_windows, METH_FASTCALL,
     "Windows of the occluded objects' second pass (core.py)."},
    {"error_ranges", (PyCFunction)(void (*)(void))k_error_ranges, METH_FASTCALL,
     "Near and far range of the error columns, Eq. 8 (core.py)."},
    {"object_columns", (PyCFunction)(void (*)(void))k_object_columns, METH_FASTCALL,
     "Range and azimuth columns of Stage IV's output objects (core.py)."},
    {"fused_objects", (PyCFunction)(void (*)(void))k_fused_objects, METH_FASTCALL,
     "Stage IV's output objects from their columns (core.py)."},
    {"track_step", (PyCFunction)(void (*)(void))k_track_step, METH_FASTCALL,
     "The tracker's scan step (tracking/tracker.py)."},
    {"lsap", (PyCFunction)(void (*)(void))k_lsap, METH_FASTCALL,
     "Minimum-cost assignment (the tracker's, on its own)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_kernels",
    "Stage IV's inner loops, compiled (bit-identical to the NumPy code in polar.py and rays.py), "
    "and the tracker's scan step (tracking/tracker.py).",
    -1, methods,
};

/* Bumped whenever a function is added or changes: _native.py uses the module only when this
   is the version it was written for (a stale build then falls back to NumPy, not to a crash). */
#define KERNELS_VERSION 9

PyMODINIT_FUNC PyInit__kernels(void) {
    s_range_m = PyUnicode_InternFromString("range_m");
    s_azimuth_deg = PyUnicode_InternFromString("azimuth_deg");
    s_object_id = PyUnicode_InternFromString("object_id");
    if (s_range_m == NULL || s_azimuth_deg == NULL || s_object_id == NULL) return NULL;
    PyObject *m = PyModule_Create(&module);
    if (m != NULL && PyModule_AddIntConstant(m, "VERSION", KERNELS_VERSION) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
