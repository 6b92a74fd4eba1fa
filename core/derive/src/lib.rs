//! `#[derive(Params)]`: turns the doc comments of a plugin's parameter struct into the
//! parameter schema that `tela plugins` and the scenario reference print.
//!
//! The struct's own doc comment (first line) is the plugin's one-line description; each field's
//! doc comment is that parameter's description (state units there). A field is optional when it
//! carries `#[serde(default)]` / `#[serde(default = "...")]`, or when the struct has a container
//! level `#[serde(default)]`; its default value is then read off `Default`/the default function
//! at run time and printed in RON, so the printed default cannot drift from the code.

use proc_macro::TokenStream;
use quote::quote;
use syn::{parse_macro_input, Attribute, Data, DeriveInput, Expr, Fields, Lit, Meta};

fn doc_of(attrs: &[Attribute]) -> String {
    let mut lines = Vec::new();
    for a in attrs {
        if !a.path().is_ident("doc") {
            continue;
        }
        if let Meta::NameValue(nv) = &a.meta {
            if let Expr::Lit(l) = &nv.value {
                if let Lit::Str(s) = &l.lit {
                    lines.push(s.value().trim().to_string());
                }
            }
        }
    }
    // Paragraphs are joined; blank doc lines become paragraph breaks.
    let mut out = String::new();
    for l in lines {
        if l.is_empty() {
            out.push('\n');
        } else {
            if !out.is_empty() && !out.ends_with('\n') {
                out.push(' ');
            }
            out.push_str(&l);
        }
    }
    out.trim().to_string()
}

/// What `#[serde(...)]` says about defaults: `None` (required), `Some(None)` (`default`),
/// `Some(Some(path))` (`default = "path"`).
fn serde_default(attrs: &[Attribute]) -> Option<Option<syn::ExprPath>> {
    let mut found = None;
    for a in attrs {
        if !a.path().is_ident("serde") {
            continue;
        }
        let _ = a.parse_nested_meta(|m| {
            if m.path.is_ident("default") {
                if m.input.peek(syn::Token![=]) {
                    let s: syn::LitStr = m.value()?.parse()?;
                    found = Some(s.parse::<syn::ExprPath>().ok());
                } else {
                    found = Some(None);
                }
            } else if m.input.peek(syn::Token![=]) {
                let _: syn::Expr = m.value()?.parse()?;
            } else if m.input.peek(syn::token::Paren) {
                let content;
                syn::parenthesized!(content in m.input);
                let _: proc_macro2::TokenStream = content.parse()?;
            }
            Ok(())
        });
    }
    found
}

fn serde_rename(attrs: &[Attribute]) -> Option<String> {
    let mut found = None;
    for a in attrs {
        if !a.path().is_ident("serde") {
            continue;
        }
        let _ = a.parse_nested_meta(|m| {
            if m.path.is_ident("rename") && m.input.peek(syn::Token![=]) {
                let s: syn::LitStr = m.value()?.parse()?;
                found = Some(s.value());
            } else if m.input.peek(syn::Token![=]) {
                let _: syn::Expr = m.value()?.parse()?;
            } else if m.input.peek(syn::token::Paren) {
                let content;
                syn::parenthesized!(content in m.input);
                let _: proc_macro2::TokenStream = content.parse()?;
            }
            Ok(())
        });
    }
    found
}

/// `#[serde(skip)]`: run-time state, not a parameter.
fn serde_skip(attrs: &[Attribute]) -> bool {
    attrs.iter().any(|a| {
        a.path().is_ident("serde") && {
            let t = quote!(#a).to_string().replace(' ', "");
            t.contains("(skip)")
                || t.contains("(skip,")
                || t.contains(",skip)")
                || t.contains(",skip,")
        }
    })
}

#[proc_macro_derive(Params)]
pub fn derive_params(input: TokenStream) -> TokenStream {
    let input = parse_macro_input!(input as DeriveInput);
    let name = &input.ident;
    let summary = doc_of(&input.attrs);
    let container_default = serde_default(&input.attrs).is_some();
    let mut entries = Vec::new();
    if let Data::Struct(s) = &input.data {
        if let Fields::Named(named) = &s.fields {
            for f in &named.named {
                if serde_skip(&f.attrs) {
                    continue;
                }
                let ident = f.ident.as_ref().unwrap();
                let key = serde_rename(&f.attrs).unwrap_or_else(|| ident.to_string());
                let doc = doc_of(&f.attrs);
                let ty = &f.ty;
                let ty_str = quote!(#ty).to_string().replace(' ', "");
                let default = match serde_default(&f.attrs) {
                    Some(Some(path)) => quote! { Some(::tela_core::registry::ron_value(&#path())) },
                    Some(None) => {
                        quote! { Some(::tela_core::registry::ron_value(&<#ty as ::core::default::Default>::default())) }
                    }
                    None if container_default => {
                        quote! { Some(::tela_core::registry::ron_value(&<#name as ::core::default::Default>::default().#ident)) }
                    }
                    None => quote! { None },
                };
                entries.push(quote! {
                    ::tela_core::registry::ParamDoc {
                        name: #key,
                        ty: #ty_str,
                        doc: #doc,
                        default: #default,
                    }
                });
            }
        }
    }
    let expanded = quote! {
        impl ::tela_core::registry::Params for #name {
            fn summary() -> &'static str { #summary }
            fn params() -> ::std::vec::Vec<::tela_core::registry::ParamDoc> {
                vec![#(#entries),*]
            }
        }
    };
    expanded.into()
}
