/*  What a query or a rule body may call (included by taskgames.pl).

    Queries and rule files come from other people, so the check is an allowlist: a goal is
    walked before it runs and every predicate it can call must be listed here, be one of the
    knowledge base's exported predicates, or be defined by a rule file that passed the same
    check. library(sandbox) is not used: it trusts message hooks and format/2 directives,
    which once let print_message/2 run shell/1 (issue 12, tests/security/).

    Meta-arguments (findall/3, maplist/3, ...) are checked recursively; a goal that is only
    known at run time (call(G) with G unbound) is refused. catch/3 is not allowed, so the
    time and memory limits cannot be caught by the query's own code.
*/

%   Predicates with no goal arguments that a query may call.
allowed_pi(true/0). allowed_pi(fail/0). allowed_pi(false/0). allowed_pi(!/0).
allowed_pi(repeat/0).
allowed_pi((=)/2). allowed_pi((\=)/2). allowed_pi((==)/2). allowed_pi((\==)/2).
allowed_pi((@<)/2). allowed_pi((@>)/2). allowed_pi((@=<)/2). allowed_pi((@>=)/2).
allowed_pi(compare/3). allowed_pi(unify_with_occurs_check/2).
allowed_pi(var/1). allowed_pi(nonvar/1). allowed_pi(atom/1). allowed_pi(number/1).
allowed_pi(integer/1). allowed_pi(float/1). allowed_pi(atomic/1). allowed_pi(compound/1).
allowed_pi(callable/1). allowed_pi(is_list/1). allowed_pi(string/1). allowed_pi(ground/1).
allowed_pi((is)/2). allowed_pi((=:=)/2). allowed_pi((=\=)/2). allowed_pi((<)/2).
allowed_pi((>)/2). allowed_pi((=<)/2). allowed_pi((>=)/2).
allowed_pi(between/3). allowed_pi(succ/2). allowed_pi(plus/3).
allowed_pi(functor/3). allowed_pi(arg/3). allowed_pi((=..)/2). allowed_pi(copy_term/2).
allowed_pi(term_variables/2).
allowed_pi(atom_codes/2). allowed_pi(atom_chars/2). allowed_pi(char_code/2).
allowed_pi(atom_length/2). allowed_pi(atom_concat/3). allowed_pi(sub_atom/5).
allowed_pi(atom_number/2). allowed_pi(number_codes/2). allowed_pi(number_chars/2).
allowed_pi(atom_string/2). allowed_pi(number_string/2). allowed_pi(string_concat/3).
allowed_pi(string_chars/2). allowed_pi(string_codes/2). allowed_pi(string_code/3).
allowed_pi(string_to_atom/2). allowed_pi(string_length/2). allowed_pi(sub_string/5).
allowed_pi(split_string/4). allowed_pi(string_lower/2). allowed_pi(string_upper/2).
allowed_pi(upcase_atom/2). allowed_pi(downcase_atom/2). allowed_pi(atomic_list_concat/2).
allowed_pi(atomic_list_concat/3).
allowed_pi(member/2). allowed_pi(memberchk/2). allowed_pi(append/3). allowed_pi(append/2).
allowed_pi(length/2). allowed_pi(nth0/3). allowed_pi(nth1/3). allowed_pi(last/2).
allowed_pi(reverse/2). allowed_pi(msort/2). allowed_pi(sort/2). allowed_pi(sort/4).
allowed_pi(list_to_set/2). allowed_pi(sum_list/2). allowed_pi(sumlist/2).
allowed_pi(max_list/2). allowed_pi(min_list/2). allowed_pi(max_member/2).
allowed_pi(min_member/2). allowed_pi(numlist/3). allowed_pi(select/3). allowed_pi(selectchk/3).
allowed_pi(subtract/3). allowed_pi(intersection/3). allowed_pi(union/3). allowed_pi(delete/3).
allowed_pi(nextto/3). allowed_pi(permutation/2). allowed_pi(flatten/2).
allowed_pi(pairs_keys_values/3). allowed_pi(pairs_keys/2). allowed_pi(pairs_values/2).
allowed_pi(list_to_ord_set/2). allowed_pi(ord_union/3). allowed_pi(ord_subtract/3).
allowed_pi(ord_memberchk/2). allowed_pi(ord_intersection/3).

%   meta_arg(Name/Arity, ArgumentPosition, ExtraArguments): goal arguments, checked in turn.
meta_arg(call/N, 1, X) :- between(1, 8, N), X is N - 1.
meta_arg(findall/3, 2, 0). meta_arg(findall/4, 2, 0).
meta_arg(forall/2, 1, 0). meta_arg(forall/2, 2, 0).
meta_arg(aggregate_all/3, 2, 0).
meta_arg(once/1, 1, 0). meta_arg(ignore/1, 1, 0). meta_arg((\+)/1, 1, 0).
meta_arg(limit/2, 2, 0). meta_arg(offset/2, 2, 0).
meta_arg(distinct/1, 1, 0). meta_arg(distinct/2, 2, 0).
meta_arg(bagof/3, 2, 0). meta_arg(setof/3, 2, 0).
meta_arg(maplist/N, 1, X) :- between(2, 5, N), X is N - 1.
meta_arg(include/3, 1, 1). meta_arg(exclude/3, 1, 1). meta_arg(partition/4, 1, 1).
meta_arg(foldl/N, 1, X) :- between(4, 6, N), X is N - 1.
meta_arg(predsort/3, 1, 3).
meta_arg(phrase/2, 1, 2). meta_arg(phrase/3, 1, 2).

%   Names people reach for that are refused on purpose, with the reason in the error.
refused_why(PI, "it writes output; a query's answers are its bindings") :-
    memberchk(PI, [print_message/2, format/1, format/2, format/3, write/1, writeln/1,
                   print/1, write_canonical/1, writeq/1, nl/0, tab/1, put_char/1,
                   write_term/2, portray_clause/1, print_message_lines/3, with_output_to/2,
                   format_atom/3, write/2, writeln/2, nl/1, print/2, writeq/2, format/4]).
refused_why(PI, "the query's time and memory limits must not be caught") :-
    memberchk(PI, [catch/3, catch_with_backtrace/3, call_cleanup/2, setup_call_cleanup/3,
                   throw/1, call_with_time_limit/2, call_with_depth_limit/3,
                   call_with_inference_limit/3]).
refused_why(PI, "text is parsed only as the query itself") :-
    memberchk(PI, [term_to_atom/2, term_string/2, term_string/3, atom_to_term/3,
                   read_term_from_atom/3, read_term/2, read_term/3, read/1, sformat/3]).

%!  allowed_goal(+M, +Defined, +G) is det.
%   G may run in query module M, where Defined lists the Name/Arity of rule-file predicates;
%   throws error(permission_error(call, sandboxed, PI), allowlist(Why)) or an
%   existence_error for a predicate nobody defines.
allowed_goal(_, _, G) :- var(G), !,
    throw(error(instantiation_error, allowlist(G))).
allowed_goal(_, _, M:G) :- !,
    throw(error(permission_error(call, sandboxed, M:G), allowlist(qualified))).
allowed_goal(M, D, (A, B)) :- !, allowed_goal(M, D, A), allowed_goal(M, D, B).
allowed_goal(M, D, (A ; B)) :- !, allowed_goal(M, D, A), allowed_goal(M, D, B).
allowed_goal(M, D, (A -> B)) :- !, allowed_goal(M, D, A), allowed_goal(M, D, B).
allowed_goal(M, D, (A *-> B)) :- !, allowed_goal(M, D, A), allowed_goal(M, D, B).
allowed_goal(_, _, G) :- \+ callable(G), !, throw(error(type_error(callable, G), allowlist)).
allowed_goal(M, D, G) :-
    functor(G, N, A), PI = N/A,
    (   PI = (^)/2, G = (_^Inner)               % V^Goal inside bagof/setof
    ->  allowed_goal(M, D, Inner)
    ;   findall(I-X, meta_arg(PI, I, X), Metas), Metas \== []
    ->  forall(member(I-X, Metas), ( arg(I, G, Arg), allowed_closure(M, D, Arg, X) ))
    ;   allowed_pi(PI) -> true
    ;   module_property(tg_kb, exports(Ex)), memberchk(PI, Ex) -> true
    ;   memberchk(PI, D) -> true
    ;   refused_why(PI, Why)
    ->  throw(error(permission_error(call, sandboxed, PI), allowlist(Why)))
    ;   known_elsewhere(G)
    ->  throw(error(permission_error(call, sandboxed, PI), allowlist(not_listed)))
    ;   throw(error(existence_error(procedure, PI), allowlist))
    ).

%   A closure called with X more arguments: Params>>Body (library(yall)), Free/Lambda, or a
%   partial goal.
allowed_closure(_, _, C, _) :- var(C), !, throw(error(instantiation_error, allowlist(C))).
allowed_closure(M, D, _/Lambda, X) :- !, allowed_closure(M, D, Lambda, X).
allowed_closure(M, D, Params>>Body, X) :- !,
    (   is_list(Params) -> length(Params, P) ; P = 0 ),
    Extra is max(0, X - P),
    allowed_closure(M, D, Body, Extra).
allowed_closure(M, D, C, 0) :- !, allowed_goal(M, D, C).
allowed_closure(M, D, C, X) :-
    (   callable(C) -> true ; throw(error(type_error(callable, C), allowlist)) ),
    length(More, X), C =.. L0, append(L0, More, L), G =.. L,
    allowed_goal(M, D, G).

%   A predicate that exists somewhere (system, a library) but is not on the list.
known_elsewhere(G) :- predicate_property(system:G, defined), !.
known_elsewhere(G) :- functor(G, N, A), '$in_library'(N, A, _), !.
