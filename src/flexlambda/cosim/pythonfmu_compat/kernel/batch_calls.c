/* get_real / set_real of one repeated batch, without a Python frame.

   pythonfmu's C wrapper calls the slave's get_real(vrs) and set_real(vrs,
   values) by name at every communication step. When the batch is a whole
   slot list of the slave (see flexlambda.cosim.fmu.slave), the call only hands out
   or replaces one attribute, and the Python frame around that costs about as
   much as the rest of our side of the call. slave.py then puts one of the
   functions below into the instance's __dict__, where the wrapper's lookup
   finds it before the class's method.

   A function is bound to its batch: (value references as C longs, a weak
   reference to the slave, the attribute's name, the class's Python method).
   Anything it does not recognize (another batch, a value that is not a list
   of the batch's length, a failing attribute access) goes to the Python
   method, which handles every case and never raises: no exception may reach
   pythonfmu's wrapper (see slave.py). The reference to the slave is weak,
   since the slave's __dict__ holds the function.

   Limited API (3.10): the FMU's host may run another Python than the build. */
#define Py_LIMITED_API 0x030A0000
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <string.h>

enum { BATCH, OWNER, NAME, FALLBACK, N_FIELDS };

/* Whether vrs is a list of exactly the batch's value references. */
static int is_batch(PyObject *vrs, PyObject *batch)
{
    if (!PyList_CheckExact(vrs))
        return 0;
    Py_ssize_t n = PyList_Size(vrs);
    if ((size_t)n * sizeof(long) != (size_t)PyBytes_Size(batch))
        return 0;
    const long *expected = (const long *)PyBytes_AsString(batch);
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *item = PyList_GetItem(vrs, i);
        if (!PyLong_CheckExact(item))
            return 0;
        long vr = PyLong_AsLong(item);
        if (vr != expected[i]) {
            PyErr_Clear(); /* an int out of range sets one */
            return 0;
        }
    }
    return 1;
}

static Py_ssize_t batch_size(PyObject *batch)
{
    return PyBytes_Size(batch) / (Py_ssize_t)sizeof(long);
}

/* The slave (a new reference), or NULL when it is gone. */
static PyObject *owner_of(PyObject *ref)
{
    PyObject *owner = PyWeakref_GetObject(ref);
    if (owner == NULL || owner == Py_None) {
        PyErr_Clear();
        return NULL;
    }
    Py_INCREF(owner);
    return owner;
}

/* fallback(owner, *args): the Python method, for everything else. */
static PyObject *call_fallback(PyObject *bound, PyObject *owner, PyObject *const *args, Py_ssize_t nargs)
{
    PyObject *arguments = PyTuple_New(nargs + 1), *result;
    Py_ssize_t i;
    if (arguments == NULL)
        return NULL;
    Py_INCREF(owner);
    PyTuple_SetItem(arguments, 0, owner);
    for (i = 0; i < nargs; i++) {
        Py_INCREF(args[i]);
        PyTuple_SetItem(arguments, i + 1, args[i]);
    }
    result = PyObject_Call(PyTuple_GetItem(bound, FALLBACK), arguments, NULL);
    Py_DECREF(arguments);
    return result;
}

/* n zeros: what a failed get returns (the wrapper reads as many values as it asked for). */
static PyObject *zeros(Py_ssize_t n)
{
    PyObject *list = PyList_New(n);
    Py_ssize_t i;
    for (i = 0; list != NULL && i < n; i++)
        PyList_SetItem(list, i, PyFloat_FromDouble(0.0));
    return list;
}

static PyObject *read_batch(PyObject *bound, PyObject *const *args, Py_ssize_t nargs)
{
    PyObject *batch = PyTuple_GetItem(bound, BATCH);
    PyObject *owner = owner_of(PyTuple_GetItem(bound, OWNER));
    if (owner == NULL) /* unreachable while the wrapper holds the slave; still no exception */
        return zeros(nargs == 1 && PyList_CheckExact(args[0]) ? PyList_Size(args[0]) : 0);
    if (nargs == 1 && is_batch(args[0], batch)) {
        PyObject *values = PyObject_GetAttr(owner, PyTuple_GetItem(bound, NAME));
        if (values != NULL && PyList_CheckExact(values) && PyList_Size(values) == batch_size(batch)) {
            Py_DECREF(owner);
            return values;
        }
        Py_XDECREF(values);
        PyErr_Clear();
    }
    PyObject *result = call_fallback(bound, owner, args, nargs);
    Py_DECREF(owner);
    return result;
}

static PyObject *write_batch(PyObject *bound, PyObject *const *args, Py_ssize_t nargs)
{
    PyObject *batch = PyTuple_GetItem(bound, BATCH);
    PyObject *owner = owner_of(PyTuple_GetItem(bound, OWNER));
    if (owner == NULL)
        Py_RETURN_NONE;
    if (nargs == 2 && PyList_CheckExact(args[1]) && PyList_Size(args[1]) == batch_size(batch)
            && is_batch(args[0], batch)) {
        /* The wrapper builds the values list afresh for every call and keeps no reference. */
        if (PyObject_SetAttr(owner, PyTuple_GetItem(bound, NAME), args[1]) == 0) {
            Py_DECREF(owner);
            Py_RETURN_NONE;
        }
        PyErr_Clear();
    }
    PyObject *result = call_fallback(bound, owner, args, nargs);
    Py_DECREF(owner);
    return result;
}

static PyMethodDef read_def = {"get_real", (PyCFunction)(void (*)(void))read_batch, METH_FASTCALL,
                               "get_real of the bound batch (see flexlambda.cosim.fmu.slave)"};
static PyMethodDef write_def = {"set_real", (PyCFunction)(void (*)(void))write_batch, METH_FASTCALL,
                                "set_real of the bound batch (see flexlambda.cosim.fmu.slave)"};

/* bind(kind, vrs, owner, name, fallback) -> the function for that batch. */
static PyObject *bind(PyObject *module, PyObject *args)
{
    (void)module;
    const char *kind;
    PyObject *vrs, *owner, *name, *fallback;
    if (!PyArg_ParseTuple(args, "sOOUO:bind", &kind, &vrs, &owner, &name, &fallback))
        return NULL;
    PyMethodDef *def = strcmp(kind, "get") == 0 ? &read_def : strcmp(kind, "set") == 0 ? &write_def : NULL;
    if (def == NULL) {
        PyErr_SetString(PyExc_ValueError, "bind: kind is 'get' or 'set'");
        return NULL;
    }
    if (!PyCallable_Check(fallback)) {
        PyErr_SetString(PyExc_TypeError, "bind: the fallback must be callable");
        return NULL;
    }
    PyObject *sequence = PySequence_Fast(vrs, "bind: the value references are a sequence");
    if (sequence == NULL)
        return NULL;
    Py_ssize_t n = PySequence_Size(sequence);
    PyObject *batch = PyBytes_FromStringAndSize(NULL, n * (Py_ssize_t)sizeof(long));
    if (batch == NULL) {
        Py_DECREF(sequence);
        return NULL;
    }
    long *out = (long *)PyBytes_AsString(batch);
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *item = PySequence_GetItem(sequence, i);
        out[i] = item == NULL ? -1 : PyLong_AsLong(item);
        Py_XDECREF(item);
        if (out[i] == -1 && PyErr_Occurred()) {
            Py_DECREF(sequence);
            Py_DECREF(batch);
            return NULL;
        }
    }
    Py_DECREF(sequence);
    PyObject *ref = PyWeakref_NewRef(owner, NULL);
    if (ref == NULL) {
        Py_DECREF(batch);
        return NULL;
    }
    Py_INCREF(name);
    Py_INCREF(fallback);
    PyObject *bound = PyTuple_New(N_FIELDS);
    if (bound == NULL) {
        Py_DECREF(batch);
        Py_DECREF(ref);
        Py_DECREF(name);
        Py_DECREF(fallback);
        return NULL;
    }
    PyTuple_SetItem(bound, BATCH, batch);
    PyTuple_SetItem(bound, OWNER, ref);
    PyTuple_SetItem(bound, NAME, name);
    PyTuple_SetItem(bound, FALLBACK, fallback);
    PyObject *function = PyCFunction_NewEx(def, bound, NULL);
    Py_DECREF(bound);
    return function;
}

static PyMethodDef module_methods[] = {
    {"bind", bind, METH_VARARGS,
     "bind(kind, vrs, owner, name, fallback): get_real ('get') or set_real ('set') of one batch "
     "that is the list attribute `name` of `owner`; every other call goes to fallback(owner, ...)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module_def = {
    PyModuleDef_HEAD_INIT, "_batch_calls", "get_real / set_real of one repeated batch in C.", -1,
    module_methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__batch_calls(void)
{
    return PyModule_Create(&module_def);
}
