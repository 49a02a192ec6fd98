// pinshim: Pinocchio's C++ algorithms behind plain C functions, for the compiled stage and sample
// loops of boomdyn.sim.compiled (numba kernels that call these by name).
//
// bind(model, data, fext) takes the Python-side pinocchio Model, Data and StdVec_Force of external
// forces (boost.python holds the C++ objects: extract gives their addresses, the very objects
// pin.aba works on) and returns a context: a capsule that holds the three objects alive and
// frees itself with its last reference; address(context) is what the C functions take. bd_fk,
// bd_aba, bd_minv and bd_rnea run forwardKinematics(q, v), aba(q, v, tau, fext),
// computeMinverse(q) and rnea(q, v, a, fext) on it: the overloads the Python bindings call, from
// the same library (libpinocchio_default's explicit instantiations), so the results are the same
// bits as pin.aba & co. Arrays are passed as addresses of float64 buffers of nq or nv entries.
//
// Built by setup.py during `pip install` as the optional extension boomdyn.base._pinshim, against
// the Pinocchio wheel of the build environment; pinocchio_version is that Pinocchio's version,
// which boomdyn.base.native checks against the one it runs with.
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <boost/python.hpp>
#include <cstdint>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/config.hpp>
#include <pinocchio/multibody.hpp>

namespace bp = boost::python;
using pinocchio::Data;
using pinocchio::Force;
using pinocchio::Model;
typedef PINOCCHIO_ALIGNED_STD_VECTOR(Force) ForceVector;
typedef Eigen::Map<const Eigen::VectorXd> ConstVector;

struct Context {
  Model *model;
  Data *data;
  ForceVector *fext;
  PyObject *owners[3];  // the Python objects holding the three: kept alive with the context
};

static inline Context *ctx(int64_t c) { return reinterpret_cast<Context *>(c); }
static inline ConstVector vec(intptr_t p, int n) { return ConstVector(reinterpret_cast<const double *>(p), n); }

extern "C" {
void bd_fk(int64_t c, intptr_t q, intptr_t v) {
  Context *x = ctx(c);
  pinocchio::forwardKinematics(*x->model, *x->data, vec(q, x->model->nq), vec(v, x->model->nv));
}
void bd_aba(int64_t c, intptr_t q, intptr_t v, intptr_t tau) {
  Context *x = ctx(c);
  const int nq = x->model->nq, nv = x->model->nv;
  pinocchio::aba(*x->model, *x->data, vec(q, nq), vec(v, nv), vec(tau, nv), *x->fext);
}
void bd_minv(int64_t c, intptr_t q) {
  Context *x = ctx(c);
  pinocchio::computeMinverse(*x->model, *x->data, vec(q, x->model->nq));
}
void bd_rnea(int64_t c, intptr_t q, intptr_t v, intptr_t a) {
  Context *x = ctx(c);
  const int nq = x->model->nq, nv = x->model->nv;
  pinocchio::rnea(*x->model, *x->data, vec(q, nq), vec(v, nv), vec(a, nv), *x->fext);
}
}

static void release_context(Context *x) {
  for (PyObject *o : x->owners) Py_XDECREF(o);
  delete x;
}

static void release(PyObject *capsule) {
  release_context(static_cast<Context *>(PyCapsule_GetPointer(capsule, "pinshim.Context")));
}

static PyObject *bind(PyObject *, PyObject *args) {
  PyObject *m, *d, *f;
  if (!PyArg_ParseTuple(args, "OOO", &m, &d, &f)) return nullptr;
  Context *x = new Context();  // owners null until bound
  try {
    bp::object om{bp::handle<>(bp::borrowed(m))}, od{bp::handle<>(bp::borrowed(d))},
        of{bp::handle<>(bp::borrowed(f))};
    x->model = &bp::extract<Model &>(om)();
    x->data = &bp::extract<Data &>(od)();
    x->fext = &bp::extract<ForceVector &>(of)();
  } catch (...) {
    delete x;
    PyErr_Clear();
    PyErr_SetString(PyExc_TypeError, "bind(model, data, fext): pinocchio Model, Data, StdVec_Force");
    return nullptr;
  }
  if ((int)x->fext->size() != x->model->njoints) {
    delete x;
    PyErr_SetString(PyExc_ValueError, "bind: fext must have one force per joint");
    return nullptr;
  }
  x->owners[0] = m, x->owners[1] = d, x->owners[2] = f;
  for (PyObject *o : x->owners) Py_INCREF(o);
  PyObject *capsule = PyCapsule_New(x, "pinshim.Context", release);
  if (capsule == nullptr) release_context(x);
  return capsule;
}

static PyObject *address(PyObject *, PyObject *capsule) {
  void *x = PyCapsule_GetPointer(capsule, "pinshim.Context");
  if (x == nullptr) return nullptr;  // not a context: the capsule's TypeError/ValueError
  return PyLong_FromLongLong(reinterpret_cast<long long>(x));
}

static PyMethodDef methods[] = {{"bind", bind, METH_VARARGS, "bind(model, data, fext) -> context"},
                                {"address", address, METH_O, "address(context) -> int"},
                                {nullptr, nullptr, 0, nullptr}};
static PyModuleDef module = {PyModuleDef_HEAD_INIT, "boomdyn.base._pinshim", nullptr, -1, methods};
PyMODINIT_FUNC PyInit__pinshim() {
  PyObject *m = PyModule_Create(&module);
  if (m != nullptr && PyModule_AddStringConstant(m, "pinocchio_version", PINOCCHIO_VERSION) < 0) {
    Py_DECREF(m);
    return nullptr;
  }
  return m;
}
