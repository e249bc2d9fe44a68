/* The C library's exp and pow over a float64 buffer, element by element, and
 * matrix-vector products summed in index order.
 *
 * laws/portable.py's loops without the Python calls per element: the same libm
 * functions (math.exp and math.pow call them), so the same bits, at NumPy's speed.
 * Built with the contraction and vectorisation that could change a result turned off
 * (setup.py). portable.py falls back to its Python loops when this is not built.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

static int
float64_buffer(PyObject *object, Py_buffer *view, int writable)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(object, view, flags) < 0) {
        return -1;
    }
    if (view->itemsize != (Py_ssize_t)sizeof(double) || view->format == NULL
            || strcmp(view->format, "d") != 0) {
        PyBuffer_Release(view);
        PyErr_SetString(PyExc_TypeError, "expected a C-contiguous float64 array");
        return -1;
    }
    return 0;
}

static PyObject *
exp_into(PyObject *module, PyObject *values)
{
    Py_buffer view;
    if (float64_buffer(values, &view, 1) < 0) {
        return NULL;
    }
    double *x = (double *)view.buf;
    Py_ssize_t n = view.len / (Py_ssize_t)sizeof(double);
    for (Py_ssize_t i = 0; i < n; i++) {
        x[i] = exp(x[i]);
    }
    PyBuffer_Release(&view);
    Py_RETURN_NONE;
}

static PyObject *
power_into(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "power_into(bases, exponent, out)");
        return NULL;
    }
    double exponent = PyFloat_AsDouble(args[1]);
    if (exponent == -1.0 && PyErr_Occurred()) {
        return NULL;
    }
    Py_buffer bases, out;
    if (float64_buffer(args[0], &bases, 0) < 0) {
        return NULL;
    }
    if (float64_buffer(args[2], &out, 1) < 0) {
        PyBuffer_Release(&bases);
        return NULL;
    }
    if (bases.len != out.len) {
        PyBuffer_Release(&bases);
        PyBuffer_Release(&out);
        PyErr_SetString(PyExc_ValueError, "bases and out differ in size");
        return NULL;
    }
    const double *base = (const double *)bases.buf;
    double *result = (double *)out.buf;
    Py_ssize_t n = bases.len / (Py_ssize_t)sizeof(double);
    for (Py_ssize_t i = 0; i < n; i++) {
        result[i] = pow(base[i], exponent);
    }
    PyBuffer_Release(&bases);
    PyBuffer_Release(&out);
    Py_RETURN_NONE;
}

/* out = matrix @ vector (transpose 0) or vector @ matrix (transpose 1), each sum in
 * index order from 0.0: what the Python loops in portable.py compute. */
static PyObject *
products(PyObject *const *args, Py_ssize_t nargs, int transpose)
{
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "expected (matrix, vector, out)");
        return NULL;
    }
    Py_buffer m, v, o;
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT;
    if (PyObject_GetBuffer(args[0], &m, flags) < 0) {
        return NULL;
    }
    if (float64_buffer(args[1], &v, 0) < 0) {
        PyBuffer_Release(&m);
        return NULL;
    }
    if (float64_buffer(args[2], &o, 1) < 0) {
        PyBuffer_Release(&m);
        PyBuffer_Release(&v);
        return NULL;
    }
    Py_ssize_t rows = m.ndim == 2 ? m.shape[0] : -1, columns = m.ndim == 2 ? m.shape[1] : -1;
    Py_ssize_t inner = transpose ? rows : columns, outer = transpose ? columns : rows;
    const Py_ssize_t d = (Py_ssize_t)sizeof(double);
    if (m.ndim != 2 || m.format == NULL || strcmp(m.format, "d") != 0
            || v.len != inner * d || o.len != outer * d) {
        PyBuffer_Release(&m);
        PyBuffer_Release(&v);
        PyBuffer_Release(&o);
        PyErr_SetString(PyExc_ValueError, "expected a C-contiguous float64 matrix and "
                        "vectors of its sizes");
        return NULL;
    }
    const double *a = (const double *)m.buf, *x = (const double *)v.buf;
    double *y = (double *)o.buf;
    for (Py_ssize_t i = 0; i < outer; i++) {
        double sum = 0.0;
        for (Py_ssize_t k = 0; k < inner; k++) {
            sum += (transpose ? a[k * columns + i] : a[i * columns + k]) * x[k];
        }
        y[i] = sum;
    }
    PyBuffer_Release(&m);
    PyBuffer_Release(&v);
    PyBuffer_Release(&o);
    Py_RETURN_NONE;
}

static PyObject *
matvec_into(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    return products(args, nargs, 0);
}

static PyObject *
vecmat_into(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    return products(args, nargs, 1);
}

static PyMethodDef methods[] = {
    {"matvec_into", (PyCFunction)(void (*)(void))matvec_into, METH_FASTCALL,
     "matvec_into(matrix, vector, out): out = matrix @ vector, sums in index order"},
    {"vecmat_into", (PyCFunction)(void (*)(void))vecmat_into, METH_FASTCALL,
     "vecmat_into(vector_matrix, vector, out): out = vector @ matrix, sums in index order"},
    {"exp_into", exp_into, METH_O, "exp_into(values): values[i] = exp(values[i])"},
    {"power_into", (PyCFunction)(void (*)(void))power_into, METH_FASTCALL,
     "power_into(bases, exponent, out): out[i] = pow(bases[i], exponent)"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_libm", "libm's exp and pow over float64 buffers", -1, methods,
};

PyMODINIT_FUNC
PyInit__libm(void)
{
    return PyModule_Create(&module);
}
