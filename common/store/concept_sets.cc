// Store: concept sets (versioned, frozen ones immutable) and skill libraries (one per task,
// replaced whole).
#include <set>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/store/store.h"
#include "common/store/store_internal.h"
#include "common/util/identifier.h"
#include "common/util/status_macros.h"

namespace concepttree::store {

using internal::ParseBlob;
using internal::Q;

namespace {

absl::Status ValidateConceptSet(const v1::ConceptSet& in) {
  RETURN_IF_ERROR(util::CheckIdentifier("concept_set.task", in.task()));
  if (in.version() < 0)
    return absl::InvalidArgumentError(absl::StrCat("concept_set.version must be >= 0 (0 = next), got ", in.version()));
  if (in.concepts_size() == 0) return absl::InvalidArgumentError("concept_set.concepts is empty");
  std::set<std::string> names;
  for (int i = 0; i < in.concepts_size(); ++i) {
    const std::string& n = in.concepts(i).name();
    RETURN_IF_ERROR(util::CheckIdentifier(absl::StrCat("concept_set.concepts[", i, "].name"), n));
    if (!names.insert(n).second)
      return absl::InvalidArgumentError(absl::StrCat("concept_set.concepts[", i, "].name ", Q(n), " appears twice"));
  }
  return absl::OkStatus();
}

absl::Status ValidateTaskAndVersion(const std::string& task, int version) {
  if (task.empty()) return absl::InvalidArgumentError("task is empty");
  if (version < 0) return absl::InvalidArgumentError(absl::StrCat("version must be >= 0 (0 = latest), got ", version));
  return absl::OkStatus();
}

absl::Status ValidateSkillLibrary(const v1::SkillLibrary& lib) {
  RETURN_IF_ERROR(util::CheckIdentifier("skill_library.task", lib.task()));
  if (lib.skills_size() == 0) return absl::InvalidArgumentError("skill_library.skills is empty");
  std::set<std::string> names;
  for (int i = 0; i < lib.skills_size(); ++i) {
    const std::string& n = lib.skills(i).name();
    if (n.empty()) return absl::InvalidArgumentError(absl::StrCat("skill_library.skills[", i, "].name is empty"));
    if (!names.insert(n).second)
      return absl::InvalidArgumentError(absl::StrCat("skill_library.skills[", i, "].name ", Q(n), " appears twice"));
  }
  for (int i = 0; i < lib.expert_sequence_size(); ++i) {
    if (!names.count(lib.expert_sequence(i)))
      return absl::InvalidArgumentError(absl::StrCat("skill_library.expert_sequence[", i, "] ",
                                                     Q(lib.expert_sequence(i)), " is not one of the library's skills"));
  }
  return absl::OkStatus();
}

}  // namespace

// ---------------------------------------------------------------------------------------
// Concept sets

absl::StatusOr<v1::ConceptSet> Store::ReadConceptSet(const std::string& task, int version) {
  ASSIGN_OR_RETURN(Statement q,
                   db_->Prepare(version == 0 ? "SELECT concept_set_id, version, frozen FROM concept_sets "
                                               "WHERE task = ? ORDER BY version DESC LIMIT 1"
                                             : "SELECT concept_set_id, version, frozen FROM concept_sets "
                                               "WHERE task = ? AND version = ?"));
  q.BindText(1, task);
  if (version != 0) q.BindInt(2, version);
  ASSIGN_OR_RETURN(bool row, q.Step());
  if (!row) {
    if (version == 0) return absl::NotFoundError(absl::StrCat("task ", Q(task), " has no concept set"));
    return absl::NotFoundError(absl::StrCat("concept set ", Q(task), " version ", version, " not found"));
  }
  const int64_t id = q.ColumnInt64(0);
  v1::ConceptSet set;
  set.set_task(task);
  set.set_version(q.ColumnInt(1));
  set.set_frozen(q.ColumnBool(2));
  ASSIGN_OR_RETURN(Statement c,
                   db_->Prepare("SELECT name, description FROM concepts WHERE concept_set_id = ? ORDER BY position"));
  c.BindInt64(1, id);
  while (true) {
    ASSIGN_OR_RETURN(bool crow, c.Step());
    if (!crow) break;
    auto* c_out = set.add_concepts();
    c_out->set_name(c.ColumnText(0));
    c_out->set_description(c.ColumnText(1));
  }
  return set;
}

absl::Status Store::InsertConcepts(int64_t concept_set_id, const v1::ConceptSet& set) {
  for (int i = 0; i < set.concepts_size(); ++i) {
    ASSIGN_OR_RETURN(Statement c, db_->Prepare("INSERT INTO concepts (concept_set_id, position, name, description) "
                                               "VALUES (?, ?, ?, ?)"));
    c.BindInt64(1, concept_set_id);
    c.BindInt(2, i);
    c.BindText(3, set.concepts(i).name());
    c.BindText(4, set.concepts(i).description());
    RETURN_IF_ERROR(c.Run());
  }
  if (set.frozen()) {
    ASSIGN_OR_RETURN(Statement f, db_->Prepare("UPDATE concept_sets SET frozen = 1 WHERE concept_set_id = ?"));
    f.BindInt64(1, concept_set_id);
    RETURN_IF_ERROR(f.Run());
  }
  return absl::OkStatus();
}

absl::Status Store::InsertConceptSetRows(const v1::ConceptSet& set) {
  RETURN_IF_ERROR(EnsureTask(set.task()));
  const int64_t now = NowNs();
  {
    ASSIGN_OR_RETURN(Statement ins, db_->Prepare("INSERT INTO concept_sets (task, version, frozen, created_ns, "
                                                 "updated_ns) VALUES (?, ?, 0, ?, ?)"));
    ins.BindText(1, set.task());
    ins.BindInt(2, set.version());
    ins.BindInt64(3, now);
    ins.BindInt64(4, now);
    RETURN_IF_ERROR(ins.Run());
  }
  return InsertConcepts(db_->LastInsertRowId(), set);
}

absl::StatusOr<v1::ConceptSet> Store::PutConceptSet(const v1::ConceptSet& in) {
  RETURN_IF_ERROR(ValidateConceptSet(in));
  absl::MutexLock lock(&mu_);
  Transaction txn(db_.get());
  RETURN_IF_ERROR(txn.Begin());
  RETURN_IF_ERROR(EnsureTask(in.task()));
  int version = in.version();
  int64_t id = 0;
  const int64_t now = NowNs();
  if (version == 0) {
    ASSIGN_OR_RETURN(Statement q, db_->Prepare("SELECT coalesce(max(version), 0) + 1 FROM concept_sets WHERE task = ?"));
    q.BindText(1, in.task());
    RETURN_IF_ERROR(q.Step().status());
    version = q.ColumnInt(0);
  } else {
    ASSIGN_OR_RETURN(Statement q, db_->Prepare("SELECT concept_set_id, frozen FROM concept_sets "
                                               "WHERE task = ? AND version = ?"));
    q.BindText(1, in.task());
    q.BindInt(2, version);
    ASSIGN_OR_RETURN(bool row, q.Step());
    if (row) {
      id = q.ColumnInt64(0);
      if (q.ColumnBool(1)) {
        // A retry of the very same frozen set is harmless; anything else is a change.
        ASSIGN_OR_RETURN(v1::ConceptSet existing, ReadConceptSet(in.task(), version));
        v1::ConceptSet same = in;
        same.set_frozen(true);
        if (same.SerializeAsString() == existing.SerializeAsString()) return existing;
        return absl::FailedPreconditionError(
            absl::StrCat("concept set ", Q(in.task()), " version ", version,
                         " is frozen and never changes; store the edit as a new version (version 0)"));
      }
    }
  }
  if (id == 0) {
    v1::ConceptSet numbered = in;
    numbered.set_version(version);
    RETURN_IF_ERROR(InsertConceptSetRows(numbered));
  } else {
    ASSIGN_OR_RETURN(Statement del, db_->Prepare("DELETE FROM concepts WHERE concept_set_id = ?"));
    del.BindInt64(1, id);
    RETURN_IF_ERROR(del.Run());
    ASSIGN_OR_RETURN(Statement upd, db_->Prepare("UPDATE concept_sets SET updated_ns = ? WHERE concept_set_id = ?"));
    upd.BindInt64(1, now);
    upd.BindInt64(2, id);
    RETURN_IF_ERROR(upd.Run());
    RETURN_IF_ERROR(InsertConcepts(id, in));
  }
  ASSIGN_OR_RETURN(v1::ConceptSet out, ReadConceptSet(in.task(), version));
  RETURN_IF_ERROR(txn.Commit());
  return out;
}

absl::StatusOr<v1::ConceptSet> Store::GetConceptSet(const std::string& task, int version) {
  RETURN_IF_ERROR(ValidateTaskAndVersion(task, version));
  absl::MutexLock lock(&mu_);
  return ReadConceptSet(task, version);
}

absl::StatusOr<std::vector<v1::ConceptSet>> Store::ListConceptSets(const std::string& task) {
  if (task.empty()) return absl::InvalidArgumentError("task is empty");
  absl::MutexLock lock(&mu_);
  std::vector<int> versions;
  {
    ASSIGN_OR_RETURN(Statement q, db_->Prepare("SELECT version FROM concept_sets WHERE task = ? ORDER BY version"));
    q.BindText(1, task);
    while (true) {
      ASSIGN_OR_RETURN(bool row, q.Step());
      if (!row) break;
      versions.push_back(q.ColumnInt(0));
    }
  }
  std::vector<v1::ConceptSet> out;
  for (int v : versions) {
    ASSIGN_OR_RETURN(v1::ConceptSet s, ReadConceptSet(task, v));
    out.push_back(std::move(s));
  }
  return out;
}

absl::StatusOr<v1::ConceptSet> Store::FreezeConceptSet(const std::string& task, int version) {
  RETURN_IF_ERROR(ValidateTaskAndVersion(task, version));
  absl::MutexLock lock(&mu_);
  Transaction txn(db_.get());
  RETURN_IF_ERROR(txn.Begin());
  ASSIGN_OR_RETURN(v1::ConceptSet set, ReadConceptSet(task, version));
  if (set.frozen()) return set;
  ASSIGN_OR_RETURN(Statement f, db_->Prepare("UPDATE concept_sets SET frozen = 1, updated_ns = ? "
                                             "WHERE task = ? AND version = ?"));
  f.BindInt64(1, NowNs());
  f.BindText(2, task);
  f.BindInt(3, set.version());
  RETURN_IF_ERROR(f.Run());
  RETURN_IF_ERROR(txn.Commit());
  set.set_frozen(true);
  return set;
}

// ---------------------------------------------------------------------------------------
// Skill libraries

absl::StatusOr<v1::SkillLibrary> Store::PutSkillLibrary(const v1::SkillLibrary& lib) {
  RETURN_IF_ERROR(ValidateSkillLibrary(lib));
  absl::MutexLock lock(&mu_);
  Transaction txn(db_.get());
  RETURN_IF_ERROR(txn.Begin());
  RETURN_IF_ERROR(UpsertSkillLibrary(lib));
  RETURN_IF_ERROR(txn.Commit());
  return lib;
}

absl::Status Store::UpsertSkillLibrary(const v1::SkillLibrary& lib) {
  RETURN_IF_ERROR(EnsureTask(lib.task()));
  ASSIGN_OR_RETURN(Statement q, db_->Prepare("INSERT INTO skill_libraries (task, library, updated_ns) VALUES (?, ?, ?) "
                                             "ON CONFLICT (task) DO UPDATE SET library = excluded.library, "
                                             "updated_ns = excluded.updated_ns"));
  q.BindText(1, lib.task());
  q.BindBlob(2, lib.SerializeAsString());
  q.BindInt64(3, NowNs());
  return q.Run();
}

absl::StatusOr<v1::SkillLibrary> Store::GetSkillLibrary(const std::string& task) {
  if (task.empty()) return absl::InvalidArgumentError("task is empty");
  absl::MutexLock lock(&mu_);
  ASSIGN_OR_RETURN(Statement q, db_->Prepare("SELECT library FROM skill_libraries WHERE task = ?"));
  q.BindText(1, task);
  ASSIGN_OR_RETURN(bool row, q.Step());
  if (!row) return absl::NotFoundError(absl::StrCat("task ", Q(task), " has no skill library"));
  v1::SkillLibrary lib;
  RETURN_IF_ERROR(ParseBlob(q.ColumnBlob(0), &lib, absl::StrCat("skill library of ", Q(task))));
  return lib;
}

}  // namespace concepttree::store
