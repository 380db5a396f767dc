// CGAL as this crate builds it. Every C++ file includes this before any CGAL header (build.rs
// checks that each starts with it), so that all of them read CGAL's headers alike.
//
// The exact constructions kernel (Epeck: the union's solids, the alpha wrap's inner
// constructions) works out a number's exact value at most once, when a predicate first needs it.
// Where CGAL is built for threads, Lazy.h guards that with a std::call_once per number, and each
// first call on glibc ends in a system call (a futex wake), even with one thread. No exact
// number of ours is read or worked on by one thread while another works on it (works out its
// value, which also rewrites its interval): each union and each wrap makes its own from
// doubles; a union on two threads makes its two halves apart, each from its own solids' points,
// and unites them only after the helper is done with its half, and the thread that frees its
// Nef polyhedra only lets go of numbers (union.cpp); the flow's second thread uses the inexact
// kernel only. So Lazy.h alone is read as for a program without threads. Everything else stays
// as CGAL ships it, its thread-local statics too: each thread still has its own shared zero of
// each exact type, so two unions on two threads stay apart, and its reference counts, atomic
// once a process has a second thread. Same cages; the octopus's union took 0.92 of its time
// (medians of 9).
#ifndef OBBCAGE_CPP_CGAL_H
#define OBBCAGE_CPP_CGAL_H

#ifdef CGAL_CONFIG_H
#error "obbcage/cpp/cgal.h must come before every CGAL header"
#endif

#include <CGAL/config.h>

// What Lazy.h includes, read first with CGAL's own settings (each is guarded, so Lazy.h below
// does not read it again).
#include <CGAL/basic.h>
#include <CGAL/Bbox_2.h>
#include <CGAL/Bbox_3.h>
#include <CGAL/Default.h>
#include <CGAL/Handle.h>
#include <CGAL/Kernel/Return_base_tag.h>
#include <CGAL/Kernel/Type_mapper.h>
#include <CGAL/Object.h>
#include <CGAL/Origin.h>
#include <CGAL/Profile_counter.h>
#include <CGAL/is_iterator.h>
#include <CGAL/min_max_n.h>
#include <CGAL/transforming_iterator.h>
#include <CGAL/tss.h>

#ifdef CGAL_HAS_THREADS
#undef CGAL_HAS_THREADS
#include <CGAL/Lazy.h>
#define CGAL_HAS_THREADS
#else
#include <CGAL/Lazy.h>
#endif

#endif  // OBBCAGE_CPP_CGAL_H
