/*
 * What the package's compiled modules share (setup.py builds each with this folder on its include
 * path): the LU solve of a small dense system and the checked buffers of their arguments.
 * Plain C on Python's buffer protocol; include it after Python.h, math.h and string.h.
 */
#ifndef QUADRUPED_DYN_SMALL_H
#define QUADRUPED_DYN_SMALL_H

/* LU with partial pivoting (the first largest |pivot| of the column, as LAPACK's dgetf2) and the
 * solve of A y = b, in place (the row swaps applied to b as they are made); returns 1 when a
 * pivot is exactly zero (LAPACK's info > 0, where numpy.linalg.solve raises). A is n x n,
 * row-major. */
static int lu_solve(double *A, double *b, int n) {
    for (int k = 0; k < n; ++k) {
        int p = k;
        double best = fabs(A[k * n + k]);
        for (int i = k + 1; i < n; ++i) {
            double v = fabs(A[i * n + k]);
            if (v > best) {
                best = v;
                p = i;
            }
        }
        if (A[p * n + k] == 0.0) return 1;
        if (p != k) {
            for (int j = 0; j < n; ++j) {
                double t = A[k * n + j];
                A[k * n + j] = A[p * n + j];
                A[p * n + j] = t;
            }
            double t = b[k];
            b[k] = b[p];
            b[p] = t;
        }
        double inv = 1.0 / A[k * n + k];
        for (int i = k + 1; i < n; ++i) {
            double l = A[i * n + k] * inv;
            A[i * n + k] = l;
            if (l != 0.0) {
                for (int j = k + 1; j < n; ++j) A[i * n + j] -= l * A[k * n + j];
            }
            b[i] -= l * b[k];
        }
    }
    for (int i = n - 1; i >= 0; --i) {
        double s = b[i];
        for (int j = i + 1; j < n; ++j) s -= A[i * n + j] * b[j];
        b[i] = s / A[i * n + i];
    }
    return 0;
}

/* The buffer of argument ``name`` of ``func``: C-contiguous (PyBUF_SIMPLE), writable when asked,
 * of exactly n_items items of itemsize bytes; else the Python error set and -1. */
static int get(PyObject *obj, Py_buffer *view, Py_ssize_t n_items, Py_ssize_t itemsize,
               int writable, const char *func, const char *name) {
    if (PyObject_GetBuffer(obj, view, writable ? PyBUF_WRITABLE : PyBUF_SIMPLE) < 0) return -1;
    if (view->len != n_items * itemsize) {
        PyErr_Format(PyExc_ValueError, "%s: %s has %zd bytes, expected %zd", func, name, view->len,
                     n_items * itemsize);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

#endif
